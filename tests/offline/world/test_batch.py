"""The batched core: independence of robots, auto-reset, track and start assignment, seeding."""

import numpy as np
import pytest

from offline.world.sim import BatchSim
from offline.world.track import TWO_SEGMENT_SPECS, build_track
from onboard.control.pursuit import pursuit_angular_velocity
from onboard.errors import ConfigError, RacerError


def rollout(sim, steps, seed):
    """Random steering from a seeded generator; returns stacked obs, rewards, flags."""
    rng = np.random.default_rng(seed)
    out = [sim.reset()]
    rewards, flags = [], []
    for _ in range(steps):
        obs, r, term, trunc, _ = sim.step(rng.uniform(-0.4, 0.4, sim.num_envs))
        out.append(obs)
        rewards.append(r)
        flags.append(term | trunc)
    return np.array(out), np.array(rewards), np.array(flags)


def test_same_seed_same_run_other_seed_other_run():
    kw = dict(track_noise=True, seed=11)
    a = rollout(BatchSim(16, **kw), 150, 0)
    b = rollout(BatchSim(16, **kw), 150, 0)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    c = rollout(BatchSim(16, track_noise=True, seed=12), 150, 0)
    assert not np.array_equal(a[0], c[0])
    # reset(seed) restarts the same sequence of episodes.
    sim = BatchSim(4, seed=1)
    first = sim.reset(seed=5)
    specs = sim.track_specs
    sim.step(np.zeros(4))
    np.testing.assert_array_equal(sim.reset(seed=5), first)
    assert sim.track_specs == specs


def test_each_robot_in_a_batch_runs_exactly_as_it_would_alone():
    specs = ["-90,45", "30,-75", "oval-cw", "0,90"]
    starts = ["L", "C", "R", "C"]
    batch = BatchSim(4, tracks=specs, starts=starts, seed=0, autoreset=False)
    batch.reset()
    alone = [BatchSim(1, tracks=[s], starts=starts[i], seed=0, autoreset=False) for i, s in enumerate(specs)]
    for sim in alone:
        sim.reset()
    theta, has_pair = np.zeros(4), np.zeros(4, bool)
    for _ in range(400):
        w = pursuit_angular_velocity(theta, has_pair, gain=1.0 + 0.2 * np.arange(4))
        obs, r, term, trunc, info = batch.step(w)
        for i, sim in enumerate(alone):
            o1, r1, t1, tr1, info1 = sim.step(w[i : i + 1])
            np.testing.assert_array_equal(o1[0], obs[i])
            assert r1[0] == r[i] and t1[0] == term[i] and tr1[0] == trunc[i]
            assert info1["progress"][0] == info["progress"][i]
        theta, has_pair = info["theta"], info["has_pair"]


def test_autoreset_returns_the_next_first_obs_and_keeps_the_last_in_info():
    sim = BatchSim(3, tracks=["straight"], starts="C", max_steps=7, seed=0)
    first = sim.reset()
    for _ in range(7):
        obs, r, term, trunc, info = sim.step(np.zeros(3))
    assert trunc.all() and not term.any()
    np.testing.assert_array_equal(obs, first)  # the new episode's first observation
    assert not np.array_equal(info["final_obs"], first)  # the old episode's last
    assert (info["episode_steps"] == 7).all()
    np.testing.assert_allclose(sim.poses, 0.0)
    _, _, _, _, info = sim.step(np.zeros(3))
    assert (info["episode_steps"] == 1).all()


def test_a_step_never_changes_the_arrays_an_earlier_step_returned():
    # A replay buffer keeps (obs, action, reward, next obs): the previous step's obs must still be the
    # state the action was taken in after the next step auto-resets that robot.
    sim = BatchSim(2, tracks=["straight"], starts="C", max_steps=5, seed=0)
    sim.reset()
    for _ in range(4):
        before, *_ = sim.step(np.zeros(2))
    kept = before.copy()
    _, _, _, trunc, info = sim.step(np.zeros(2))
    assert trunc.all()
    np.testing.assert_array_equal(before, kept)


def test_remembered_first_views_equal_the_worked_out_ones():
    # Short tracks from random starts: many resets, most of them of a (track, start) seen before.
    def run(remember: bool):
        sim = BatchSim(24, tracks=["0x3", "-60x4", "45@6x3"], track_assignment="random", seed=5)
        if not remember:
            sim._first_views = None  # every reset works its first view out
        sim.reset()
        rng, trace = np.random.default_rng(1), []
        for _ in range(300):
            obs, r, term, trunc, info = sim.step(rng.uniform(-0.4, 0.4, 24))
            trace.append((obs, r, term, trunc, info["progress"], info["deviation"], *sim.observed_pair(),
                          sim._vertex.copy(), sim._piece.copy(), sim._s.copy(), sim._deviation.copy()))
        return trace, sim

    remembered, sim = run(True)
    assert sim._first_views.known.sum() == 9  # all 3 tracks x 3 starts met, each worked out once
    worked_out, _ = run(False)
    for a, b in zip(remembered, worked_out, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    assert BatchSim(2, track_noise=True)._first_views is None  # noise draws anew at every reset


def test_episode_reward_sums_the_episode():
    sim = BatchSim(2, tracks=["left"], starts="C", seed=0)
    sim.reset()
    total = np.zeros(2)
    for _ in range(20):
        _, r, _, _, info = sim.step(np.zeros(2))
        total += r
    np.testing.assert_allclose(info["episode_reward"], total)


def test_random_tracks_starts_and_noise_per_episode():
    sim = BatchSim(512, track_noise=True, seed=3)
    sim.reset()
    assert len(set(sim.track_specs)) > 120 and set(sim.track_specs) <= set(TWO_SEGMENT_SPECS)
    starts = {round(float(y), 6) for y in sim.poses[:, 1]}
    assert starts == {-0.5, 0.0, 0.5}
    ids0, xy0, yaw0 = sim.marker_positions(0)
    base = build_track(sim.track_specs[0])
    np.testing.assert_array_equal(ids0, base.marker_ids)
    assert 0 < np.abs(xy0 - base.marker_xy).max() <= 0.05 + 1e-6
    sim.reset()
    xy1 = sim.marker_positions(0)[1]
    assert xy1.shape != xy0.shape or not np.allclose(xy1, xy0)


def test_tracks_cycle_over_robots_or_draw_per_episode():
    sim = BatchSim(5, tracks=["left", "right"], seed=0)
    sim.reset()
    assert sim.track_specs == ["left", "right", "left", "right", "left"]
    drawn = BatchSim(200, tracks=["left", "right"], track_assignment="random", seed=0)
    drawn.reset()
    assert set(drawn.track_specs) == {"left", "right"}


def test_bad_arguments_are_refused_with_a_message():
    with pytest.raises(RacerError, match="bad segment"):
        BatchSim(2, tracks=["left", "zigzag"])
    with pytest.raises(ConfigError, match="unknown start"):
        BatchSim(2, starts="X")
    with pytest.raises(ConfigError, match="unknown camera preset"):
        BatchSim(2, camera="gopro")
