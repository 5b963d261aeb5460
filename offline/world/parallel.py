"""The batched simulator over several processes: BatchSim's step and reset, the robots sharded.

One numpy BatchSim is single-threaded and bound by memory traffic, so a second core only helps from a
second process. ParallelBatchSim(num_envs, workers=W, **BatchSim keywords) splits the robots into W
contiguous shards, each owned by a BatchSim in its own process: shard 0 in the calling process, shards
1..W-1 in W-1 worker processes. A step writes the actions into shared memory, wakes every worker
through its pipe, steps shard 0, and waits for each worker to have written its rows of the results
into a shared output block; it costs the slowest shard's step plus the synchronisation. Stepping
shard 0 in the caller instead of in a third process keeps W busy processes on W cores. Pipes, because
a round trip measured cheapest and a dead worker reads as end of file instead of a hang (the figures
are in docs/simulator.md).

Shared memory is multiprocessing.RawArray: anonymous (its file is unlinked at creation), so nothing
is left in /dev/shm whatever happens to the processes. Workers come from multiprocessing's fork
server, a clean single-threaded process that has imported this module once: cheaper than spawning
(no interpreter start and imports per worker) and, unlike forking the caller, safe when the caller
holds threads (torch).

Results: each robot keeps its own track and start assignment (robot i races tracks[i % len(tracks)]
and starts at starts[i % len(starts)], as in one BatchSim), and shard k's generator is seeded with
SeedSequence(seed).spawn(W)[k]. Without random draws (fixed tracks and starts, no track noise, no
detection noise or dropout) every robot runs exactly as in one BatchSim of all N; with them a run is
deterministic under a seed and equal to BatchSims of the shards, not to one BatchSim of all N.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import time
import traceback
import weakref
from collections.abc import Sequence

import numpy as np

from offline.world.sim import BatchSim
from onboard import contract as C
from onboard.errors import ConfigError

# Everything a step returns, in BatchSim's order, with its dtype; info holds the fields after the first
# four. Observations are (C.OBS_SIZE,) per robot, the others one value per robot.
_STEP_DTYPES = {
    "obs": np.float32, "reward": np.float64, "terminated": np.bool_, "truncated": np.bool_,
    "finished": np.bool_, "crashed": np.bool_, "lost": np.bool_, "progress": np.float64,
    "deviation": np.float64, "has_pair": np.bool_, "theta": np.float32, "episode_steps": np.int64,
    "episode_reward": np.float64, "final_obs": np.float32, "lap_time_s": np.float64,
    "distance_units": np.float64, "progress_units": np.float64,
}
STEP_FIELDS = tuple(
    (name, dtype, (C.OBS_SIZE,) if name.endswith("obs") else ()) for name, dtype in _STEP_DTYPES.items()
)

WORKER_JOIN_S = 5.0  # how long close() waits for a worker to exit before killing it
# How long a waiting end polls its pipe before it blocks in recv(): a process blocked in recv() is slow
# to run again once its message arrives (its idle core sleeps), so polling makes a step's
# synchronisation cheaper (benches/bench_sim_sync.py, docs/simulator.md). Bounded, so that a worker
# between the steps of a slow caller (a training update) gives its core back.
POLL_BEFORE_BLOCKING_S = 0.002


def _receive(conn):
    """conn.recv(), polling for up to POLL_BEFORE_BLOCKING_S first (a closed pipe polls ready)."""
    give_up = time.perf_counter() + POLL_BEFORE_BLOCKING_S
    while not conn.poll(0) and time.perf_counter() < give_up:
        pass
    return conn.recv()


def _layout(num_envs: int) -> tuple[list[tuple[str, slice, np.dtype, tuple]], int]:
    """(name, byte range, dtype, shape) of each step field laid end to end in one block; its size."""
    layout, offset = [], 0
    for name, dtype, shape in STEP_FIELDS:
        dtype, shape = np.dtype(dtype), (num_envs, *shape)
        offset = -(-offset // 8) * 8  # 8-byte aligned
        size = dtype.itemsize * math.prod(shape)
        layout.append((name, slice(offset, offset + size), dtype, shape))
        offset += size
    return layout, offset


def _views(block: np.ndarray, layout) -> dict[str, np.ndarray]:
    """The step fields as arrays over a uint8 block (slicing a numpy array is cheaper than
    np.frombuffer on the RawArray itself)."""
    return {name: block[rng].view(dtype).reshape(shape) for name, rng, dtype, shape in layout}


def _rotated(values, first: int):
    """A per-robot cycle (robot i gets values[i % len]) as seen by a shard whose first robot is `first`."""
    if values is None or isinstance(values, str):
        return values
    values = list(values)
    k = first % len(values)
    return values[k:] + values[:k]


class _Shard:
    """A BatchSim of the robots `rows`, reading its actions from and writing its results into the
    shared arrays (in the caller for shard 0, in a worker process for the others)."""

    def __init__(self, rows: slice, num_envs: int, sim_kwargs: dict, actions, outputs):
        self.sim = BatchSim(rows.stop - rows.start, **sim_kwargs)
        self.w, self.v = np.frombuffer(actions, np.float64).reshape(2, num_envs)[:, rows]
        block = np.frombuffer(outputs, np.uint8)
        self.out = {name: array[rows] for name, array in _views(block, _layout(num_envs)[0]).items()}

    def run(self, command: str, arg) -> None:
        out = self.out
        if command == "reset":
            out["obs"][:] = self.sim.reset(seed=arg)
            return
        obs, r, terminated, truncated, info = self.sim.step(self.w, self.v if arg else None)
        out["obs"][:], out["reward"][:] = obs, r
        out["terminated"][:], out["truncated"][:] = terminated, truncated
        for name, _, _ in STEP_FIELDS[4:]:
            out[name][:] = info[name]


def _worker(conn, *shard_args) -> None:
    """A worker process: build its shard, then run ("step" | "reset" | "close", arg) until told to stop.

    Each command is answered by None when done or by ("error", exception, traceback text).
    """
    try:
        shard = _Shard(*shard_args)
        conn.send(None)
        while True:
            command, arg = _receive(conn)
            if command == "close":
                return
            shard.run(command, arg)
            conn.send(None)
    except (EOFError, KeyboardInterrupt):  # the parent is gone or interrupted: nothing to report to
        return
    except Exception as exc:
        conn.send(("error", exc, traceback.format_exc()))


def _shutdown(processes, conns) -> None:
    """Ask every worker to stop, wait, kill the ones that do not; close the pipes (also from GC/exit)."""
    for conn in conns:
        try:
            conn.send(("close", None))
        except OSError:  # that worker is already gone
            pass
    for process in processes:
        process.join(WORKER_JOIN_S)
        if process.is_alive():
            process.kill()
            process.join()
    for conn in conns:
        conn.close()


class ParallelBatchSim:
    """BatchSim's reset and step for num_envs robots, sharded over `workers` processes (this one and
    workers - 1 worker processes).

    Keywords are BatchSim's (tracks, starts, track_noise, camera, width, max_steps, seed, autoreset,
    track_assignment, conditions, speed_scale, finish). Returns the same arrays as BatchSim (fresh
    ones each call, robots in order).
    Use as a context manager or call close(); the workers also stop when it is garbage collected or
    the interpreter exits. An exception in any shard is raised here (a worker's with its traceback as
    a note), after which the simulator is closed.
    """

    def __init__(
        self,
        num_envs: int,
        *,
        workers: int = 2,
        tracks: Sequence[str] | str | None = None,
        starts: str | Sequence[str] = "random",
        seed: int | None = None,
        **sim_kwargs,
    ):
        if not 1 <= workers <= num_envs:
            raise ConfigError(f"workers must be between 1 and num_envs ({num_envs}), got {workers}")
        self.num_envs, self.workers = n, w = int(num_envs), int(workers)
        if isinstance(tracks, str):
            tracks = [tracks]
        bounds = np.linspace(0, n, w + 1).astype(int)
        self._shards = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        self._layout, size = _layout(n)
        self._actions = mp.RawArray("d", 2 * n)  # float64 angular velocities, rad/s, then speeds, units/s
        self._outputs = mp.RawArray("B", size)
        self._w, self._v = np.frombuffer(self._actions, np.float64).reshape(2, n)
        self._block = np.frombuffer(self._outputs, np.uint8)
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload([__name__])  # numpy and the simulator, imported once by the server
        seeds = np.random.SeedSequence(seed).spawn(w)
        shard_args = [
            (rows, n, dict(sim_kwargs, seed=seeds[k], tracks=_rotated(tracks, rows.start),
                           starts=_rotated(starts, rows.start)), self._actions, self._outputs)
            for k, rows in enumerate(self._shards)
        ]
        self._conns, self._processes = [], []
        for k in range(1, w):
            parent_end, child_end = ctx.Pipe()
            process = ctx.Process(
                target=_worker, args=(child_end, *shard_args[k]), name=f"racer-sim-{k}", daemon=True
            )
            process.start()
            child_end.close()  # the worker holds the only other end: its death reads as EOF here
            self._conns.append(parent_end)
            self._processes.append(process)
        self._finalizer = weakref.finalize(self, _shutdown, self._processes, self._conns)
        try:
            self._local = _Shard(*shard_args[0])  # built while the workers build theirs
        except Exception:
            self.close()
            raise
        self._wait()

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Start a new episode on every robot; shard k reseeds with SeedSequence(seed).spawn(W)[k].

        Returns obs (N, 12) float32.
        """
        seeds = [None] * self.workers if seed is None else np.random.SeedSequence(seed).spawn(self.workers)
        self._send([("reset", s) for s in seeds[1:]])
        self._run_local("reset", seeds[0])
        return _views(self._block, self._layout)["obs"].copy()

    def step(self, angular_velocity_rad_s, linear_speed_units_s=None):
        """BatchSim.step for all N robots: w (N,) rad/s and v (N,) units/s (None: the constant speed),
        or one value for all -> (obs, reward, terminated, truncated, info), each of N rows."""
        self._w[:] = angular_velocity_rad_s  # raises here on a bad shape, before any worker moves
        learned_speed = linear_speed_units_s is not None
        if learned_speed:
            self._v[:] = linear_speed_units_s
        self._send([("step", learned_speed)] * (self.workers - 1))
        self._run_local("step", learned_speed)
        # One copy of the whole output block: the caller's arrays outlive the next step.
        fields = _views(self._block.copy(), self._layout)
        info = {name: fields[name] for name, _, _ in STEP_FIELDS[4:]}
        return fields["obs"], fields["reward"], fields["terminated"], fields["truncated"], info

    def close(self) -> None:
        """Stop the workers (idempotent)."""
        self._finalizer()

    def __enter__(self) -> ParallelBatchSim:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _send(self, commands) -> None:
        """commands[k - 1] to worker k (their answers are collected by _run_local)."""
        if not self._finalizer.alive:
            raise RuntimeError("ParallelBatchSim is closed")
        for conn, command in zip(self._conns, commands, strict=True):
            try:
                conn.send(command)
            except BrokenPipeError:  # a dead worker: _wait reports it
                pass

    def _run_local(self, command: str, arg) -> None:
        """Shard 0's part of a command, then the workers' answers."""
        try:
            self._local.run(command, arg)
        except Exception:
            self.close()  # the workers finish the command, then read the close
            raise
        self._wait()

    def _wait(self) -> None:
        """Every worker's answer; the first failure closes the simulator and is raised."""
        failure = None
        for k, (conn, process) in enumerate(zip(self._conns, self._processes, strict=True), start=1):
            try:
                answer = _receive(conn)
            except (EOFError, ConnectionResetError):
                process.join(WORKER_JOIN_S)
                code = process.exitcode
                answer = ("error", RuntimeError(f"simulator worker {k} died (exit code {code})"), None)
            if answer is not None and failure is None:
                failure = (k, *answer[1:])
        if failure is not None:
            self.close()
            k, exc, tb = failure
            if tb:
                rows = self._shards[k]
                exc.add_note(f"in simulator worker {k} (robots {rows.start}-{rows.stop - 1}):\n{tb}")
            raise exc
