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


def test_the_torchrl_batch_resets_done_envs_alone_and_flies_the_golden_trajectories():
    """``step_and_maybe_reset`` with the golden actions: partial resets through the ``"_reset"`` mask."""
    import torch

    from uav_torchrl.envs.torchrl_env import make_torchrl_env

    scenario = "soccer_easy"
    refs = [golden.load(scenario, s) for s in golden.SEEDS]
    env = make_torchrl_env(golden.SCENARIOS[scenario], num_envs=len(refs))
    assert env.batch_size == (len(refs),)
    env.set_seed(golden.SEEDS[0])
    td = env.reset()
    states, resets = [], [[r] for r in td["state"].numpy()]
    finals = []
    for t in range(golden.STEPS):
        td["action"] = torch.from_numpy(np.stack([ref["action"][t] for ref in refs]))
        td, next_td = env.step_and_maybe_reset(td)
        states.append(td["next", "state"].numpy())
        done = td["next", "done"].squeeze(-1).numpy()
        for i in np.flatnonzero(done):
            resets[i].append(next_td["state"][i].numpy())  # the reset observation is at the root of the next step
            finals.append((i, t))
        td = next_td
    states = np.stack(states, axis=1)
    for i, ref in enumerate(refs):
        np.testing.assert_allclose(states[i], ref["state"], atol=TOL["state"], err_msg=f"env {i}")
        np.testing.assert_allclose(np.stack(resets[i]), ref["reset_state"], atol=1e-4, err_msg=f"env {i} resets")
    # the envs ended exactly where the single env's episodes ended, and (above) the ("next", ...) state of
    # those steps is the golden final observation, not the reset one
    expected = sorted((i, t) for i, ref in enumerate(refs) for t in np.flatnonzero(ref["terminated"] | ref["truncated"]))
    assert sorted(finals) == expected and expected
    env.close()


def test_the_autoreset_contract_final_observation_in_next_reset_observation_at_the_root():
    from uav_torchrl.envs.torchrl_env import make_torchrl_env

    env = make_torchrl_env({"env": {"max_steps": 4}, "rival": {"enabled": False}}, num_envs=2)
    env.set_seed(0)
    rollout = env.rollout(10, break_when_any_done=False)  # every 4th step is truncated, in both envs
    done = rollout["next", "truncated"].squeeze(-1)
    assert done[:, 3].all() and done[:, 7].all() and done.sum() == 4
    sim_time = rollout["next", "race", "sim_time_s"]
    assert (sim_time[:, 3] > 0.19).all()  # the final observation of the episode (4 steps of 50 ms)
    assert (rollout["race", "sim_time_s"][:, 4] == 0).all()  # the next step starts from the reset observation
    assert (rollout["next", "step_count"][:, 4] == 1).all()
    env.close()


def test_gymnasium_make_vec_gives_n_races_with_next_step_autoreset():
    import gymnasium

    import uav_torchrl  # noqa: F401  (registers the id)

    scenario = "soccer_easy"
    refs = [golden.load(scenario, s) for s in golden.SEEDS]
    vec = gymnasium.make_vec(uav_torchrl.ENV_ID, num_envs=len(refs), vectorization_mode="vector_entry_point",
                             **golden.SCENARIOS[scenario])
    assert vec.metadata["autoreset_mode"] == gymnasium.vector.AutoresetMode.NEXT_STEP
    obs, infos = vec.reset(seed=golden.SEEDS[0])
    assert obs["lidar"]["points"].shape == (len(refs), 768, 3) and infos["position"].shape == (len(refs), 3)
    stream = [[] for _ in refs]  # per env: its states as a single env would see them (reset obs apart)
    episode = np.zeros(len(refs), int)
    ended = np.zeros(len(refs), bool)
    for _ in range(golden.STEPS // 2):
        actions = np.stack([ref["action"][min(len(stream[i]), golden.STEPS - 1)] for i, ref in enumerate(refs)])
        obs, rewards, terminated, truncated, infos = vec.step(actions)
        for i in range(len(refs)):
            if ended[i]:  # NEXT_STEP: this step reset env i (its action ignored), reward 0
                episode[i] += 1
                assert rewards[i] == 0 and not terminated[i] and not truncated[i]
                np.testing.assert_allclose(obs["state"][i], refs[i]["reset_state"][episode[i]], atol=1e-4)
            else:
                stream[i].append(obs["state"][i])
        ended = terminated | truncated
    assert episode.sum() >= 2
    for i, ref in enumerate(refs):
        np.testing.assert_allclose(np.stack(stream[i]), ref["state"][: len(stream[i])], atol=TOL["state"])
    vec.close()


def test_a_cast_over_more_rays_than_one_pybullet_batch_equals_the_per_env_casts():
    from uav_torchrl.envs.batch import GateRaceBatch
    from uav_torchrl.sim.ray_batch import RAY_BATCH

    batch = GateRaceBatch(24, env={"spawn": "random_segment"}, rival={"enabled": False})
    batch.reset(seed=0)
    assert 24 * 768 > RAY_BATCH
    dist, labels, _ = batch.world.cast()
    for e in (0, 11, 23):
        one_dist, one_labels, _ = batch.world.cast([e])
        np.testing.assert_array_equal(dist[e], one_dist[0])
        np.testing.assert_array_equal(labels[e], one_labels[0])
    assert (labels == 1).any(axis=1).all()  # every env sees its own gates...
    local = batch.world.origins
    assert np.linalg.norm(local[1] - local[0]) >= 2 * (52.5 + 30 + 40)  # ...and nothing of its neighbours'
    batch.close()


def test_the_compiled_flight_stack_computes_what_the_numpy_path_computes():
    """``sim/_flight.c`` (the default where ``cc`` works) against the numpy reference of
    ``CascadedController.compute`` + ``Rotors.wrench``: the same flight, step for step."""
    from uav_torchrl.sim.native import FLIGHT

    if FLIGHT.get() is None:
        pytest.skip(f"no compiled flight stack here: {FLIGHT.status()}")
    compiled = replay_batch("random_wind", golden.SEEDS[:2])
    with FLIGHT.switched_off():
        reference = replay_batch("random_wind", golden.SEEDS[:2])
    for got, ref in zip(compiled, reference):
        np.testing.assert_allclose(got["position"], ref["position"], atol=1e-9)
        np.testing.assert_allclose(got["state"], ref["state"], atol=1e-5)
