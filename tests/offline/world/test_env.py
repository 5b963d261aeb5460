"""The Gymnasium interfaces: the env checker, types, actions, reset options, the vector env."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import offline  # noqa: F401  (registers the environments)
from offline.world.env import ArucoTrackDiscreteEnv, ArucoTrackEnv
from onboard import contract as C

IDS = ["racer/ArucoTrack-v0", "racer/ArucoTrackDiscrete-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_env_checker_passes_without_warnings(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_spaces_are_bounded_and_match_the_contract():
    env = ArucoTrackEnv()
    box = env.observation_space
    assert box.shape == (C.OBS_SIZE,) and box.dtype == np.float32
    assert np.all(np.isfinite(box.low)) and np.all(np.isfinite(box.high))
    assert box.high[1] == C.OBS_Z_LIMIT and box.low[0] == -C.OBS_X_LIMIT
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert ArucoTrackDiscreteEnv().action_space == gym.spaces.Discrete(2)


def test_returns_are_python_scalars_and_episodes_end():
    env = gym.make("racer/ArucoTrack-v0", track="straight", start="C")
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    assert info["has_pair"] is True and type(info["theta"]) is float  # the pursuit baseline's input
    for _ in range(300):
        obs, r, term, trunc, info = env.step(np.zeros(1, np.float32))
        assert type(r) is float and type(term) is bool and type(trunc) is bool
        assert all(type(v) in (bool, int, float) for v in info.values())
        if term or trunc:
            break
    assert term and info["finished"] and info["progress"] == 1.0


def test_actions_map_to_the_contract_angular_velocities():
    cont = ArucoTrackEnv(track="straight", start="C")
    cont.reset(seed=0)
    cont.step(np.array([1.0], np.float32))
    assert cont.sim.poses[0, 2] == pytest.approx(C.TD3_MAX_ANGULAR_VELOCITY / C.CONTROL_RATE_HZ)
    disc = ArucoTrackDiscreteEnv(track="straight", start="C")
    for action, w in enumerate(C.DQN_ANGULAR_VELOCITIES):
        disc.reset(seed=0)
        disc.step(action)
        assert disc.sim.poses[0, 2] == pytest.approx(w / C.CONTROL_RATE_HZ)


def test_reset_options_choose_track_start_noise_and_camera():
    env = ArucoTrackEnv()
    env.reset(seed=0, options={"track": "oval-cw", "start": "L", "noise": True, "camera": "d435"})
    sim = env.sim
    assert sim.track_specs == ["oval-cw"] and sim.poses[0, 1] == 0.5
    assert sim.track_noise and sim.camera.hfov_deg == 55.0
    env.reset(seed=0)  # back to the defaults: two random segments
    assert env.sim.track_specs[0].count(",") == 1 and not env.sim.track_noise
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"speed": 2})


def test_seeded_resets_repeat():
    env = ArucoTrackEnv(noise=True)
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=42)
        trace = [obs]
        for _ in range(30):
            trace.append(env.step(np.array([0.3], np.float32))[0])
        runs.append((np.array(trace), env.sim.track_specs[0]))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]


@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_over_the_batched_core(env_id):
    envs = gym.make_vec(env_id, num_envs=8, track="straight", max_steps=20)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert envs.single_observation_space.shape == (C.OBS_SIZE,)
    obs, _ = envs.reset(seed=3)
    assert obs.shape == (8, C.OBS_SIZE)
    envs.action_space.seed(0)
    ends = 0
    for _ in range(25):
        obs, r, term, trunc, info = envs.step(envs.action_space.sample())
        ended = term | trunc
        np.testing.assert_array_equal(info["_final_obs"], ended)
        ends += ended.sum()
        if ended.any():  # same-step auto-reset: obs is the new episode's first, final_obs the last
            assert not np.array_equal(info["final_obs"][ended], obs[ended])
            assert (info["episode_steps"][ended] <= 20).all()
    assert ends >= 8  # every episode ends within max_steps = 20
    assert r.shape == (8,) and info["progress"].shape == (8,) and info["final_obs"].shape == (8, C.OBS_SIZE)
    np.testing.assert_array_equal(info["_progress"], True)
    envs.close()


def test_a_list_of_tracks_draws_one_per_episode():
    env = ArucoTrackEnv(track=["left", "right"])
    seen = set()
    for seed in range(20):
        env.reset(seed=seed)
        seen.add(env.sim.track_specs[0])
    assert seen == {"left", "right"}
