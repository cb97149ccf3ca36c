"""The batched race (N drones in one PyBullet world) behaves like N single envs: checked against golden
trajectories recorded from the single env before the batched simulator existed (``tests/golden.py``)."""

import numpy as np
import pytest

from tests import golden

TOL = {"state": 1e-4, "position": 1e-5, "reward": 1e-4, "points_sum": 1e-2}


def replay_single(scenario: str, seed: int) -> dict[str, np.ndarray]:
    """The golden stream's actions through today's ``GateRaceEnv``."""
    from uav_torchrl.envs.gate_race import GateRaceEnv

    ref = golden.load(scenario, seed)
    env = GateRaceEnv(**golden.SCENARIOS[scenario])
    obs, info = env.reset(seed=seed)
    states, positions, rewards, resets = [], [], [], [obs["state"]]
    for action in ref["action"]:
        obs, reward, terminated, truncated, info = env.step(action)
        states.append(obs["state"])
        positions.append(info["position"])
        rewards.append(reward)
        if terminated or truncated:
            obs, info = env.reset()
            resets.append(obs["state"])
    env.close()
    return {"state": np.asarray(states), "position": np.asarray(positions), "reward": np.asarray(rewards),
            "reset_state": np.asarray(resets)}


@pytest.mark.parametrize("scenario", list(golden.SCENARIOS))
def test_the_single_env_still_flies_its_golden_trajectories(scenario):
    ref = golden.load(scenario, 0)
    got = replay_single(scenario, 0)
    assert ref["gates_passed"].max() >= 1 and ref["terminated"].sum() >= 1  # the stream covers passes and resets
    for key in ("state", "position", "reward"):
        np.testing.assert_allclose(got[key], ref[key], atol=TOL.get(key, 1e-5), err_msg=key)
    np.testing.assert_allclose(got["reset_state"], ref["reset_state"], atol=1e-4)
