"""The process-parallel batched core: same results as BatchSim, seeding, lifecycle, errors."""

import gc
import multiprocessing
import os

import gymnasium as gym
import numpy as np
import pytest

import offline.world.parallel  # also registers the environments
from offline.world.camera import CameraModel
from offline.world.parallel import ParallelBatchSim
from offline.world.sim import BatchSim
from offline.world.track import TrackSpecError
from onboard.errors import ConfigError

SPECS = ["-90,45", "30,-75", "oval-cw", "0,90", "left"]
STARTS = ["L", "C", "R"]  # 3 and 5 do not divide the shard sizes: the cycles must carry across shards


def shm_entries() -> set[str]:
    return set(os.listdir("/dev/shm"))


def assert_same_step(got, want):
    for a, b in zip(got[:4], want[:4], strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape
        np.testing.assert_array_equal(a, b)
    assert list(got[4]) == list(want[4])
    for key, value in want[4].items():
        assert got[4][key].dtype == value.dtype, key
        np.testing.assert_array_equal(got[4][key], value, err_msg=key)


@pytest.mark.parametrize("autoreset", [True, False])
def test_every_robot_runs_exactly_as_in_one_batchsim_without_random_draws(autoreset):
    kw = dict(tracks=SPECS, starts=STARTS, max_steps=60, autoreset=autoreset)
    single = BatchSim(37, **kw)
    rng = np.random.default_rng(0)
    ended = np.zeros(37, bool)
    with ParallelBatchSim(37, workers=2, **kw) as sim:
        np.testing.assert_array_equal(sim.reset(), single.reset())
        for _ in range(200):
            w = rng.uniform(-0.4, 0.4, 37)
            got, want = sim.step(w), single.step(w)
            assert_same_step(got, want)
            ended |= got[2] | got[3]
    assert ended.all()  # every robot's episode ended at least once (max_steps 60 of 200)


def test_seeded_runs_with_noise_repeat_and_each_shard_is_a_batchsim_seeded_from_the_seed():
    kw = dict(track_noise=True, camera=CameraModel(noise_per_unit=0.02, dropout=0.1))
    actions = np.random.default_rng(1).uniform(-0.4, 0.4, (80, 16))

    def run(sim, robots=slice(None)):  # copies: BatchSim's next auto-reset writes into its last obs
        return np.array([sim.reset()] + [sim.step(w[robots])[0].copy() for w in actions])

    par = dict(kw, workers=2)
    with ParallelBatchSim(16, seed=3, **par) as a, ParallelBatchSim(16, seed=3, **par) as b:
        first = run(a)
        np.testing.assert_array_equal(first, run(b))
        np.testing.assert_array_equal(a.reset(seed=5), b.reset(seed=5))
    with ParallelBatchSim(16, seed=4, **par) as c:
        assert not np.array_equal(first, run(c))
    # Shard k (robots 8k..8k+7) is a BatchSim seeded with SeedSequence(seed).spawn(workers)[k].
    seeds = np.random.SeedSequence(3).spawn(2)
    halves = [run(BatchSim(8, seed=seeds[k], **kw), slice(8 * k, 8 * k + 8)) for k in range(2)]
    np.testing.assert_array_equal(np.concatenate(halves, axis=1), first)


def test_close_context_manager_and_garbage_collection_stop_the_workers_and_leave_no_shm():
    before = shm_entries()
    sim = ParallelBatchSim(8, workers=2)
    processes = list(sim._processes)
    sim.reset()
    sim.close()
    sim.close()  # idempotent
    assert not any(p.is_alive() for p in processes)
    with pytest.raises(RuntimeError, match="closed"):
        sim.step(np.zeros(8))
    with ParallelBatchSim(8, workers=2) as sim:
        processes = list(sim._processes)
    assert not any(p.is_alive() for p in processes)
    sim = ParallelBatchSim(8, workers=2)
    processes = list(sim._processes)
    del sim
    gc.collect()
    assert not any(p.is_alive() for p in processes)
    assert shm_entries() <= before


def test_an_error_in_any_shard_is_raised_once_and_closes_the_simulator(monkeypatch):
    with pytest.raises(TrackSpecError, match="zig"):  # every shard refuses it; no worker is left behind
        ParallelBatchSim(4, workers=2, tracks=["90,zig"])
    assert not multiprocessing.active_children()
    # Only the worker sees the bad spec: the caller's shard 0 (here) builds a good track, while the
    # worker process imports the real BatchSim.
    real = offline.world.parallel.BatchSim
    monkeypatch.setattr(
        offline.world.parallel, "BatchSim", lambda n, tracks, **kw: real(n, tracks=["left"], **kw)
    )
    with pytest.raises(TrackSpecError, match="zig") as caught:
        ParallelBatchSim(4, workers=2, tracks=["90,zig"])
    assert any("in simulator worker 1 (robots 2-3)" in note for note in caught.value.__notes__)
    monkeypatch.undo()
    with ParallelBatchSim(4, workers=2, tracks=["left"]) as sim:
        sim.reset()
        with pytest.raises(ValueError, match="broadcast"):  # refused before any worker moves
            sim.step(np.zeros(5))
        sim.step(np.zeros(4))
        sim._processes[0].kill()
        with pytest.raises(RuntimeError, match="worker 1 died"):
            sim.step(np.zeros(4))
        assert not any(p.is_alive() for p in sim._processes)
    with pytest.raises(ConfigError, match="workers"):
        ParallelBatchSim(2, workers=3)


def test_vector_env_with_workers_steps_like_the_single_process_one():
    kw = dict(num_envs=6, track="left", start="C", max_steps=40)
    plain = gym.make_vec("racer/ArucoTrack-v0", **kw)
    parallel = gym.make_vec("racer/ArucoTrack-v0", workers=2, **kw)
    assert isinstance(parallel.unwrapped.sim, ParallelBatchSim)
    np.testing.assert_array_equal(parallel.reset(seed=0)[0], plain.reset(seed=0)[0])
    actions = np.random.default_rng(0).uniform(-1, 1, (50, 6, 1)).astype(np.float32)
    for a in actions:
        got, want = parallel.step(a), plain.step(a)
        for x, y in zip(got[:4], want[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        for key, value in want[4].items():
            np.testing.assert_array_equal(got[4][key], value)
    processes = list(parallel.unwrapped.sim._processes)
    parallel.close()
    assert not any(p.is_alive() for p in processes)
