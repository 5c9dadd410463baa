"""The env refuses what gymnasium users get wrong (issue 26 item 9): construction values out of
range, actions that are not real numbers, and a step after the episode ended."""

import gymnasium as gym
import numpy as np
import pytest

import sim
from sim import gym_env
from sim.env_layout import InvalidAction, check_action


@pytest.mark.parametrize("name,value", [
    ("time_limit_s", -1), ("time_limit_s", 0.0), ("time_limit_s", float("nan")), ("time_limit_s", "40"),
    ("warmup_s", -5.0), ("near_miss_m", -0.1), ("peds_per_hour", -1.0), ("ego_speed", 1e9),
    ("visible_m", 0.0), ("max_peds", 0), ("max_peds", 2.5), ("n_paths", True), ("path_points", 10_000),
])
def test_invalid_construction_values_are_refused(name, value):
    with pytest.raises(ValueError, match=rf"^{name}=.*: expected an? (integer|number) in [\[(]"):
        gym_env.PedestrianCrossingEnv(**{name: value})


def test_valid_construction_values_pass():
    env = gym_env.PedestrianCrossingEnv(time_limit_s=1, warmup_s=0, near_miss_m=0.0, max_peds=np.int64(3))
    assert env.time_limit_s == 1 and env.max_peds == 3


@pytest.mark.parametrize("action", [np.array([0.5 + 0.5j]), 1 + 0j, np.array([0.2 + 0j], np.complex64), True,
                                    np.array([True]), np.array(["0.5"]), np.array([0.5], dtype=object)])
def test_actions_that_are_not_real_numbers_are_refused(action):
    with pytest.raises(InvalidAction, match="expected one real number"):
        check_action(action)


def test_real_actions_pass():
    assert check_action(np.array([-1.0], np.float32)) == pytest.approx(-6.0)
    assert check_action(np.array([1], np.int64)) == pytest.approx(3.0)


@pytest.mark.sumo
def test_step_after_the_episode_ended_needs_a_reset():
    env = gym.make(sim.ENV_ID, time_limit_s=0.5, warmup_s=3.0, max_peds=4, predictor="cv")
    try:
        env.reset(seed=1)
        out = None
        while out is None or not (out[2] or out[3]):
            out = env.step(np.array([-1.0], np.float32))
        with pytest.raises(gym.error.ResetNeeded, match="after the episode ended"):
            env.step(np.array([0.0], np.float32))
        with pytest.raises(InvalidAction, match="real number"):  # and the refusals hold mid-episode
            env.reset(seed=1)
            env.step(np.array([0.1 + 1j]))
        obs, *_ = env.step(np.array([0.0], np.float32))  # the episode goes on after a refused action
        assert np.isfinite(obs).all()
    finally:
        env.close()
