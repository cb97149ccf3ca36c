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
from uav_torchrl.envs.pipeline import build_pipeline
from uav_torchrl.models.policy import SECTORS_KEY, ModelParams, gaussian_head, make_actor_critic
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
    loc = actor.module[0](td.clone())["loc"]
    td2 = td.clone()
    td2["lidar", "sectors"] = torch.zeros(4, 9)
    torch.testing.assert_close(actor.module[0](td2)["loc"], loc)  # zero-initialised columns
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
