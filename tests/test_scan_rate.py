"""A LiDAR slower than the control loop (``lidar.rate_hz``): the env holds its last scan between scans, the
batch casts only the scans that are due, and ``NewScansOnly`` runs the point-cloud chain on new scans only."""

import numpy as np
import pytest
import torch

CFG = {"env": {"spawn": "mixed", "max_steps": 25, "start_jitter": {"position_m": 0.5, "yaw_deg": 10.0}},
       "lidar": {"rate_hz": 10.0}}
CHAIN = [{"name": "VoxelDownsample", "voxel_size": 0.15, "max_points": 512, "subsample": "random"},
         {"name": "ScoreDenoise", "pretrained": True},
         {"name": "PointSegmentation", "pretrained": True, "in_keys": [["lidar", "points_dn"], ["lidar", "mask_ds"]],
          "out_keys": [["lidar", "labels"], ["lidar", "keep"], ["lidar", "features"]]}]


def fly(env, steps: int, seed: int):
    """Observations and infos of ``steps`` steps at full forward speed with a fixed climb, reset at the end."""
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(np.array([0.6, 0.0, 0.1, 0.0], np.float32))
        out.append((obs, info))
        if terminated or truncated:
            out.append(env.reset())
    return out


def test_a_10_hz_lidar_scans_every_second_control_step_and_holds_the_scan_in_between():
    from uav_torchrl.envs.gate_race import GateRaceEnv

    env = GateRaceEnv(**CFG)
    assert env.steps_per_scan == 2
    frames = fly(env, 24, seed=3)
    env.close()
    fresh = [info["scan_fresh"] for _, info in frames]
    assert fresh[:6] == [True, False, True, False, True, False]
    for (prev, _), (obs, info) in zip(frames, frames[1:]):
        if not info["scan_fresh"]:  # the same scan, noise included, in the frame of the pose it was cast from
            np.testing.assert_array_equal(obs["lidar"]["points"], prev["lidar"]["points"])
            np.testing.assert_array_equal(obs["lidar"]["mask"], prev["lidar"]["mask"])
    # the drone moves at ~9 m/s: consecutive new scans see the world from different poses
    scans = [obs["lidar"]["points"] for obs, info in frames if info["scan_fresh"]]
    assert all(np.abs(a - b).max() > 0.05 for a, b in zip(scans[1:4], scans[2:5]))
    # the state vector is observed at every control step all the same
    states = [obs["state"] for obs, _ in frames[:5]]
    assert all(np.abs(a - b).max() > 1e-3 for a, b in zip(states, states[1:]))


def test_the_default_lidar_scans_at_every_step():
    from uav_torchrl.envs.gate_race import GateRaceEnv

    env = GateRaceEnv(env=CFG["env"])
    frames = fly(env, 6, seed=0)
    env.close()
    assert env.steps_per_scan == 1 and all(info["scan_fresh"] for _, info in frames)


def test_env_i_of_a_batch_with_a_slow_lidar_sees_what_the_single_env_of_seed_s_plus_i_sees():
    from uav_torchrl.envs.batch import GateRaceBatch
    from uav_torchrl.envs.gate_race import GateRaceEnv

    steps, seed = 40, 5
    batch = GateRaceBatch(3, **CFG)
    got = [[(o["lidar"]["points"], i["scan_fresh"])] for o, i in batch.reset(seed=seed)]
    action = np.array([0.6, 0.0, 0.1, 0.0], np.float32)
    for _ in range(steps):
        for i, (obs, _, terminated, truncated, info) in enumerate(batch.step(np.tile(action, (3, 1)))):
            got[i].append((obs["lidar"]["points"], info["scan_fresh"]))
            if terminated or truncated:
                obs, info = batch.reset(envs=[i])[0]
                got[i].append((obs["lidar"]["points"], info["scan_fresh"]))
    batch.close()
    for i in range(3):
        env = GateRaceEnv(**CFG)
        want = [(o["lidar"]["points"], info["scan_fresh"]) for o, info in fly(env, steps, seed + i)]
        env.close()
        assert [f for _, f in got[i]] == [f for _, f in want]
        for (a, _), (b, _) in zip(got[i], want):
            np.testing.assert_allclose(a, b, atol=1e-4)


def test_the_chain_runs_on_new_scans_only_and_equals_the_chain_run_on_every_frame():
    from transforms import NewScansOnly
    from uav_torchrl.envs.pipeline import build_pipeline
    from uav_torchrl.envs.torchrl_env import EnvFactory

    env = EnvFactory(CFG, pipeline=CHAIN, num_envs=4)()
    assert isinstance(env.transform[-1], NewScansOnly)
    env.set_seed(0)
    td = env.rollout(60, break_when_any_done=False)
    nxt = td["next"]
    fresh, done = nxt["lidar", "fresh"], nxt["done"][..., 0]
    assert done.any() and (~fresh).any() and fresh.any()
    features = nxt["lidar", "features"]
    held = ~fresh[:, 1:] & ~done[:, :-1]  # after a done step the env was reset: it holds the reset's scan
    np.testing.assert_array_equal(features[:, 1:][held].numpy(), features[:, :-1][held].numpy())
    # every frame's outputs are what the chain gives its own scan: computed on a new scan, held from the last one
    chain = build_pipeline(CHAIN)
    again = nxt.select(("lidar", "points"), ("lidar", "mask")).clone()
    for t in chain:
        again = t(again)
    torch.testing.assert_close(features, again["lidar", "features"], atol=1e-5, rtol=1e-5)
    assert torch.equal(nxt["lidar", "labels"], again["lidar", "labels"])
    # the root (reset observations after a done step) too
    root = td.select(("lidar", "points"), ("lidar", "mask")).clone()
    for t in chain:
        root = t(root)
    torch.testing.assert_close(td["lidar", "features"], root["lidar", "features"], atol=1e-5, rtol=1e-5)
    env.close()


def test_a_partial_reset_runs_the_chain_on_the_reset_envs_only():
    from transforms import NewScansOnly, PointNetFeatures

    class Counting(PointNetFeatures):
        rows = 0

        def _call(self, td):
            Counting.rows += td.batch_size.numel()
            return super()._call(td)

    wrapper = NewScansOnly(Counting.pretrained(in_keys=[("lidar", "points"), ("lidar", "mask")]))
    from tensordict import TensorDict

    def scan(n):
        return TensorDict({"lidar": {"points": torch.randn(n, 32, 3), "mask": torch.ones(n, 32, dtype=torch.bool),
                                     "fresh": torch.ones(n, dtype=torch.bool)}}, batch_size=[n])

    first = wrapper._reset(TensorDict({}, batch_size=[4]), scan(4))
    assert Counting.rows == 4
    mask = torch.tensor([[False], [True], [False], [False]])
    second = wrapper._reset(TensorDict({"_reset": mask}, batch_size=[4]), scan(4))
    assert Counting.rows == 5
    assert torch.equal(second["lidar", "features"][[0, 2, 3]], first["lidar", "features"][[0, 2, 3]])
    assert not torch.equal(second["lidar", "features"][1], first["lidar", "features"][1])
    step = scan(4)
    step["lidar", "fresh"] = torch.tensor([True, False, False, True])
    out = wrapper._call(step)
    assert Counting.rows == 7
    assert torch.equal(out["lidar", "features"][[1, 2]], second["lidar", "features"][[1, 2]])


@pytest.mark.parametrize("rate, message", [(7.0, "must divide env.world.control_hz=20"), (0.0, "positive number"),
                                           (-10.0, "positive number"), (40.0, "must divide env.world.control_hz=20")])
def test_a_rate_that_does_not_divide_the_control_rate_is_refused_with_the_valid_rates(rate, message):
    from uav_torchrl.envs.gate_race import GateRaceEnv

    with pytest.raises(ValueError, match=message) as err:
        GateRaceEnv(lidar={"rate_hz": rate})
    assert str(rate) in str(err.value) and "\n" not in str(err.value)
    if "divide" in message:
        assert "[20, 10, 5, 4, 2, 1]" in str(err.value)
