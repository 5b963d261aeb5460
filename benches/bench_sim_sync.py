"""What ParallelBatchSim's synchronisation costs per step, with the waiting ends blocking in recv()
and with them polling first (offline/world/parallel.py _receive, as ParallelBatchSim does).

A step is modelled as ParallelBatchSim runs it, without the simulator: the caller sends a command
through a pipe to a forkserver worker, both then work for SHARD_S (busy, as a shard's step keeps a
core), the worker answers and the caller waits for that answer. The figure is the step's time less
SHARD_S: the wake-ups and the pipe's own cost. Between steps the caller spends BETWEEN_S on its own
work (a policy's action), so the worker waits that long for its next command.

    python benches/bench_sim_sync.py
"""

import multiprocessing as mp
import statistics
import time

from offline.world.parallel import _receive

STEPS = 1000
SHARD_S = 0.003  # about one shard's step at N = 4096 (2048 robots)
BETWEEN_S = 0.0002  # the caller's work between steps


def busy(seconds: float) -> None:
    until = time.perf_counter() + seconds
    while time.perf_counter() < until:
        pass


def worker(conn, polling: bool) -> None:
    receive = _receive if polling else (lambda c: c.recv())
    while (work_s := receive(conn)) is not None:
        busy(work_s)
        conn.send(None)


def overheads_us(polling: bool) -> list[float]:
    ctx = mp.get_context("forkserver")
    parent, child = ctx.Pipe()
    process = ctx.Process(target=worker, args=(child, polling), daemon=True)
    process.start()
    receive = _receive if polling else (lambda c: c.recv())
    overheads = []
    for _ in range(STEPS):
        busy(BETWEEN_S)
        t0 = time.perf_counter()
        parent.send(SHARD_S)
        busy(SHARD_S)
        receive(parent)
        overheads.append((time.perf_counter() - t0 - SHARD_S) * 1e6)
    parent.send(None)
    process.join()
    return overheads


def main() -> None:
    for name, polling in (("blocking recv()", False), ("polling first (_receive)", True)):
        times = sorted(overheads_us(polling))
        p90 = times[int(0.9 * len(times))]
        print(f"synchronisation per step, {name:26s} median {statistics.median(times):7.1f} us"
              f"   p90 {p90:7.1f} us")


if __name__ == "__main__":
    main()
