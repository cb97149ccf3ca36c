"""``ObstacleSectors``: the nearest segmented obstacle per bearing sector, and the policy that reads it."""

import math

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs import Compose

from transforms import OBSTACLE_CLASS, ObstacleSectors, obstacle_sectors
from uav_torchrl.envs.config import CONF_DIR
from uav_torchrl.envs.gate_race import GateRaceEnv
from uav_torchrl.models.policy import mean_module
from uav_torchrl.envs.pipeline import build_pipeline
from uav_torchrl.models.config import SECTORS_KEY, ModelParams
from uav_torchrl.models.policy import gaussian_head, make_actor_critic
from uav_torchrl.sim.obstacles import Obstacle


def test_each_sector_reads_its_nearest_obstacle_point_and_ignores_other_classes_and_the_rest():
    # bearings 0, +30 and -30 deg at 5 / 6 / 9 m; a gate point nearer in the centre sector; one point behind,
    # one beyond the range, one masked out
    pts = torch.tensor([[5.0, 0.0, 0.2], [3.0, 0.0, 0.0], [6 * math.cos(0.5236), 6 * math.sin(0.5236), -1.0],
                        [9 * math.cos(-0.5236), 9 * math.sin(-0.5236), 0.0], [-4.0, 0.0, 0.0], [20.0, 0.0, 0.0],
                        [1.0, 0.0, 0.0], [7.0, 0.1, 0.0]])
    labels = torch.tensor([3, 1, 3, 3, 3, 3, 3, 3])
    mask = torch.tensor([True, True, True, True, True, True, False, True])
    out = obstacle_sectors(pts, labels, mask, sectors=9, fov_deg=90.0, range_m=15.0)
    expect = torch.zeros(9)
    expect[4] = 1 - 5 / 15  # the nearer of 5 m and 7 m; the gate at 3 m does not count, the masked point neither
    expect[7] = 1 - 6 / 15  # +30 deg: sectors run right (-45) to left (+45), 10 deg each
    expect[1] = 1 - 9 / 15
    torch.testing.assert_close(out, expect)
    batched = obstacle_sectors(pts.expand(2, 3, -1, -1), labels.expand(2, 3, -1), mask.expand(2, 3, -1))
    assert batched.shape == (2, 3, 9) and torch.equal(batched[1, 2], out)


def test_a_pillar_in_front_of_the_drone_reads_in_its_bearing_sector_through_the_obstacle_chain():
    """Real ray casts and the shipped four-class segmentation (transforms=obstacles): a 0.6 m pillar 6 m ahead
    and 1 m to the left lights the sectors at +9.5 deg, at its distance, and nothing else."""
    env = GateRaceEnv(env={}, rival={"enabled": False}, lidar={"noise": {"enabled": False}})
    env.reset(seed=0)
    x, y, _, _ = env.track.start
    env.world.set_obstacles((Obstacle("pillar", np.array([x + 6.0, y + 1.0, 2.0]), np.array([0.6, 0.6, 2.0]), 0.0,
                                      np.zeros(3)),))
    obs, *_ = env.step(np.zeros(4, np.float32))
    spec = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "transforms" / "obstacles.yaml"))["transforms"]
    td = TensorDict({"lidar": {"points": torch.from_numpy(obs["lidar"]["points"]),
                               "mask": torch.from_numpy(obs["lidar"]["mask"].astype(bool))}}, [])
    sectors = Compose(*build_pipeline(spec))(td)["lidar", "sectors"]
    lit = (sectors > 0).nonzero().flatten().tolist()
    assert lit and set(lit) <= {4, 5}, sectors  # bearing atan2(1, 6) = 9.5 deg: sectors [-5, 5) and [5, 15)
    distance = 15.0 * (1 - sectors.max())
    assert 5.2 < distance < 6.1, sectors  # the pillar's near face, 6.08 m to its axis less 0.3 m radius


def test_bad_settings_are_refused_with_the_value():
    with pytest.raises(ValueError, match="sectors must be a positive integer, got 0"):
        ObstacleSectors(sectors=0)
    with pytest.raises(ValueError, match=r"fov_deg must be in \(0, 360\], got 400"):
        ObstacleSectors(fov_deg=400)
    with pytest.raises(ValueError, match="classes must be non-empty"):
        ObstacleSectors(classes=[])
    with pytest.raises(ValueError, match="model.sectors must be an integer >= 0"):
        ModelParams(sectors=-1)


def test_the_heads_read_the_sectors_unscaled_and_a_fresh_head_ignores_them():
    params = ModelParams(use_features=True, feature_scale=0.1, sectors=9)
    actor, critic = make_actor_critic(25, params)
    assert list(actor.in_keys)[:3] == ["state", ("lidar", "features"), SECTORS_KEY]
    td = TensorDict({"state": torch.randn(4, 25), "lidar": {"features": torch.randn(4, 256),
                                                            "sectors": torch.rand(4, 9)}}, [4])
    loc = mean_module(actor)(td.clone())["loc"]
    td2 = td.clone()
    td2["lidar", "sectors"] = torch.zeros(4, 9)
    torch.testing.assert_close(mean_module(actor)(td2)["loc"], loc)  # zero-initialised columns
    head = gaussian_head(actor).head
    with torch.no_grad():
        head.net[0].weight.normal_(0, 0.1)
    x = torch.cat([td["state"] / head.scale, 0.1 * td["lidar", "features"], td["lidar", "sectors"]], -1)
    torch.testing.assert_close(head(td["state"], td["lidar", "features"], td["lidar", "sectors"]), head.net(x))
    assert critic(td.clone())["state_value"].shape == (4, 1)


def test_the_obstacle_class_is_the_segmentation_nets_fourth():
    from transforms import load_segmentation_model
    from transforms.pointnet import WEIGHTS_DIR

    assert OBSTACLE_CLASS == 3 and load_segmentation_model(WEIGHTS_DIR / "segment_obstacles.pt").num_classes == 4


def test_sector_frames_stack_the_last_scans_in_the_env_and_a_reset_refills_them():
    """model.sector_frames=3: the env stacks the last 3 scans' sectors (oldest first) after the chain, so that
    the heads see a moving obstacle move; each step shifts the stack by one scan, a reset fills it with the
    reset's scan (in a batch, only the envs reset), and the heads read 27 sector inputs."""
    from uav_torchrl.envs.torchrl_env import EnvFactory
    from uav_torchrl.models.encoder import policy_pipeline

    chain = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "transforms" / "obstacles.yaml"))["transforms"]
    model = ModelParams(sectors=9, sector_frames=3)
    pipeline = policy_pipeline(chain, model)
    assert pipeline[-1]["name"] == "CatFrames" and pipeline[-1]["N"] == 3
    env = EnvFactory({"obstacles": {"kind": "dynamic"}, "rival": {"enabled": False}, "env": {"time_limit_s": 2.0}},
                     pipeline=pipeline, num_envs=2)()
    assert env.observation_spec[SECTORS_KEY].shape == (2, 27)
    td = env.reset()
    previous = td[SECTORS_KEY].reshape(2, 3, 9)
    assert torch.equal(previous[:, 0], previous[:, 2])
    act = torch.tensor([[0.8, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])  # env 1 hovers, env 0 flies on
    seen, resets = 0.0, 0
    for _ in range(60):
        td["action"] = act
        stepped, td = env.step_and_maybe_reset(td)
        stacked = stepped["next", *SECTORS_KEY].reshape(2, 3, 9)
        done = stepped["next", "done"].reshape(-1)
        for e in range(2):
            assert torch.equal(stacked[e, :2], previous[e, 1:])  # shifted by one scan, the new scan last
            if done[e]:
                resets += 1
                now = td[SECTORS_KEY].reshape(2, 3, 9)[e]
                assert torch.equal(now[0], now[1]) and torch.equal(now[1], now[2])
        seen += float(stacked[:, 2].sum())
        previous = td[SECTORS_KEY].reshape(2, 3, 9)
    assert seen > 0 and resets >= 1  # some obstacle was seen; at least one env reset (2 s episodes)
    actor, _ = make_actor_critic(25, model)
    assert gaussian_head(actor).head.net[0].in_features == 25 + 256 + 27
    with pytest.raises(ValueError, match="model.sector_frames=3 stacks the sector input: it needs model.sectors > 0"):
        ModelParams(sector_frames=3)
    from uav_torchrl.export.program import _stage

    with pytest.raises(ValueError, match="an exported program takes one scan and keeps no memory"):
        _stage(build_pipeline(pipeline[-1:])[0], compact=False)  # uav-export refuses it, naming why
    with pytest.raises(ValueError, match=r"transforms\[1\] \(VoxelDownsample\) comes after a memory stage"):
        build_pipeline([{"name": "CatFrames", "N": 2, "dim": -1, "in_keys": [["lidar", "sectors"]]},
                        {"name": "VoxelDownsample"}])


def test_privileged_sectors_read_the_simulators_truth_and_are_refused_by_the_export():
    """transforms=obstacles_truth: the env writes the truth because a stage reads it, the sectors are those of
    the truth labels (a perfect obstacle detector), and uav-export refuses the policy, naming why."""
    from uav_torchrl.envs.torchrl_env import EnvFactory
    from uav_torchrl.export.program import _stage

    chain = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "transforms" / "obstacles_truth.yaml"))["transforms"]
    factory = EnvFactory({"obstacles": {"kind": "static"}, "rival": {"enabled": False}}, pipeline=chain, num_envs=2)
    assert factory.truth
    env = factory()
    env.set_seed(0)  # layouts from the seed: an unseeded reset may put no obstacle ahead within 30 steps
    td = env.reset()
    seen = 0.0
    for _ in range(30):
        td["action"] = torch.tensor([[0.8, 0.0, 0.0, 0.0]] * 2)
        stepped, td = env.step_and_maybe_reset(td)
        nxt = stepped["next"]
        labels = nxt["truth", "labels"]
        expected = obstacle_sectors(nxt["truth", "points"], labels, labels != 0)
        assert torch.equal(nxt[SECTORS_KEY], expected)
        seen += float(expected.sum())
    env.close()
    assert seen > 0  # the drones flew towards an obstacle: the truth saw it
    with pytest.raises(ValueError, match="reads the simulator's truth"):
        _stage(build_pipeline(chain[-1:])[0], compact=False)
