"""The gymnasium environment on real SUMO (libsumo), no mocks."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim
from experiments.planners import Planner, run_episode
from sim import simulate as simmod

pytestmark = pytest.mark.sumo

KW = dict(time_limit_s=12.0, warmup_s=20.0, max_peds=8)


def make(**kw):
    return gym.make(sim.ENV_ID, **{**KW, **kw})


def test_registered_and_lazy():
    assert sim.ENV_ID in gym.registry
    simmod.close_sumo()
    env = make(predictor="cv")
    assert not simmod._running  # SUMO starts in reset, not in __init__
    env.close()
    env.close()  # idempotent, also before any reset


def test_check_env():
    env = make(predictor="cv", timing_in_info=False)  # wall-clock latency would differ between runs
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def rollout(env, seed, n=40):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for i in range(n):
        obs, r, term, trunc, info = env.step(np.array([1.0 if i < 20 else -2.0], np.float32))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_seeded_reset_gives_identical_rollouts():
    env = make(predictor="cv")
    try:
        a = rollout(env, 7)
        b = rollout(env, 7)
        c = rollout(env, 8)
    finally:
        env.close()
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0][: len(c[0])][:5], c[0][:5])


def test_observation_layout_and_info():
    env = make(predictor="cv")
    try:
        obs, info = env.reset(seed=3)
        assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
        base = env.unwrapped
        per = 5 + base.n_paths * base.path_points * 2 + base.n_paths
        masks = obs[6:6 + base.max_peds * per:per]
        assert set(np.unique(masks)) <= {0.0, 1.0}
        k = int(masks.sum())
        assert k == info["n_pedestrians"] > 0
        w = obs[6 + per - base.n_paths:6 + per]  # weights of the first (nearest) walker
        assert np.isclose(w.sum(), 1.0)
        for key in ("prediction_latency_s", "min_distance_m", "collisions", "prediction_ade_m"):
            assert key in info
    finally:
        env.close()


def test_vector_env_with_two_workers():
    envs = gym.vector.AsyncVectorEnv([lambda: make(predictor="cv") for _ in range(2)])
    try:
        obs, _ = envs.reset(seed=[1, 2])
        assert obs.shape == (2, envs.single_observation_space.shape[0])
        for _ in range(5):
            obs, r, term, trunc, info = envs.step(np.ones((2, 1), np.float32))
        assert obs.shape[0] == 2 and np.all(np.isfinite(r))
    finally:
        envs.close()


def test_scripted_planner_episode_finishes():
    env = make(predictor="cv", time_limit_s=25.0)
    try:
        res = run_episode(env, Planner(env, use_predictions=True), seed=4)
    finally:
        env.close()
    assert res["steps"] <= 250
    assert res["cleared"] or res["steps"] == 250 or res["collision"]
    assert np.isfinite(res["min_distance_m"])


# -- reliability (issue 15) -------------------------------------------------------------------

FAST = dict(time_limit_s=5.0, warmup_s=3.0, max_peds=4, predictor="cv")


def _env_folders():
    import glob
    import tempfile

    return set(glob.glob(f"{tempfile.gettempdir()}/tasnsc-env-*"))


@pytest.mark.parametrize("action", [np.array([np.nan], np.float32), None, np.array([np.inf]), np.zeros(2), "fast",
                                    [[1.0]]])
def test_invalid_action_is_refused_and_the_episode_unchanged(action):
    env = make(**FAST)
    try:
        env.reset(seed=3)
        speed = env.unwrapped._speed
        with pytest.raises(gym.error.InvalidAction, match="action"):
            env.step(action)
        assert env.unwrapped._speed == speed  # nothing was applied
        obs, r, *_ = env.step(np.array([-6.0], np.float32))
        assert env.unwrapped._speed < speed and np.isfinite(r) and np.all(np.isfinite(obs))
    finally:
        env.close()


def test_second_env_in_one_process_is_refused_and_step_after_close_raises():
    # e2 without gymnasium's passive checker: it fails on the first step after a refused first reset
    e1, e2 = make(**FAST), make(**FAST, disable_env_checker=True)
    try:
        e1.reset(seed=1)
        with pytest.raises(simmod.SumoBusyError, match="AsyncVectorEnv"):
            e2.reset(seed=2)
        e1.step(np.zeros(1, np.float32))  # e1 still drives its own run
        e1.close()
        with pytest.raises(gym.error.ResetNeeded):
            e1.step(np.zeros(1, np.float32))
        e2.reset(seed=2)  # free once e1 is closed
        e2.step(np.zeros(1, np.float32))
    finally:
        e1.close()
        e2.close()


def test_failed_reset_leaves_no_temporary_folder(tmp_path):
    before = _env_folders()
    bad = tmp_path / "model.npz"
    bad.write_bytes(b"not a model")
    env = make(**{**FAST, "predictor": str(bad)})
    with pytest.raises(ValueError, match="not an .npz archive"):
        env.reset(seed=1)
    assert _env_folders() == before
    assert not simmod._owner or simmod._owner() is None
    env.close()


def test_folder_of_a_killed_env_is_swept(tmp_path):
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    p = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead = Path(tempfile.gettempdir()) / f"tasnsc-env-{p.stdout.strip()}-left"
    (dead / "net").mkdir(parents=True)
    env = make(**FAST)
    try:
        env.reset(seed=1)
        assert not dead.exists()
    finally:
        env.close()
