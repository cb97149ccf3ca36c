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


def replay_batch(scenario: str, seeds: tuple[int, ...]) -> list[dict[str, np.ndarray]]:
    """Each golden stream's actions through env i of one ``GateRaceBatch`` seeded with seeds[0]
    (so env i gets seeds[0] + i), resetting an env alone (the others keep flying) when it ends."""
    from uav_torchrl.envs.batch import GateRaceBatch

    refs = [golden.load(scenario, s) for s in seeds]
    batch = GateRaceBatch(len(seeds), **golden.SCENARIOS[scenario])
    first = batch.reset(seed=seeds[0])
    out = [{"state": [], "position": [], "reward": [], "reset_state": [obs["state"]]} for obs, _ in first]
    for t in range(golden.STEPS):
        actions = np.stack([ref["action"][t] for ref in refs])
        steps = batch.step(actions)
        ended = []
        for i, (obs, reward, terminated, truncated, info) in enumerate(steps):
            out[i]["state"].append(obs["state"])
            out[i]["position"].append(info["position"])
            out[i]["reward"].append(reward)
            if terminated or truncated:
                ended.append(i)
        for i, (obs, _) in zip(ended, batch.reset(envs=ended)):
            out[i]["reset_state"].append(obs["state"])
    batch.close()
    return [{k: np.asarray(v) for k, v in o.items()} for o in out]


@pytest.mark.parametrize("scenario", list(golden.SCENARIOS))
def test_env_i_of_a_batch_flies_the_single_env_golden_trajectory_of_seed_s_plus_i(scenario):
    """Same actions, same trajectory, across partial resets, with the rival (replayed on the fixed track,
    flown live on the random ones), gate jitter and wind."""
    for i, got in enumerate(replay_batch(scenario, golden.SEEDS)):
        ref = golden.load(scenario, golden.SEEDS[i])
        for key in ("state", "position", "reward"):
            np.testing.assert_allclose(got[key], ref[key], atol=TOL.get(key, 1e-5), err_msg=f"env {i} {key}")
        np.testing.assert_allclose(got["reset_state"], ref["reset_state"], atol=1e-4, err_msg=f"env {i} resets")
