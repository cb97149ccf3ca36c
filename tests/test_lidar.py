"""LiDAR: distances to known geometry, labels of the bodies hit, the noise model."""

import math

import numpy as np
import pytest

from uav_torchrl.sim.lidar import (LABEL_BACKGROUND, LABEL_DRONE, LABEL_GATE, LABEL_NONE, LidarParams, apply_range_noise,
                                   scan_from_hits)

from .conftest import make_env, straight_track

TOP_BAR_Z = 2.0 + 0.8 + 0.075


def one_ray_env(elevation_deg=0.0, start=(0.0, 0.0, TOP_BAR_Z, 0.0), rival=False):
    lidar = {"channels": 1, "rays_per_channel": 1, "vertical_fov_deg": [elevation_deg, elevation_deg], "noise": {"enabled": False}}
    from uav_torchrl.envs.gate_race import GateRaceEnv

    return GateRaceEnv(env={}, track=straight_track(start=start), lidar=lidar, rival={"enabled": rival})


def test_ray_at_a_known_gate_returns_its_distance_and_label():
    env = one_ray_env()
    obs, info = env.reset(seed=0)
    expected = 10.0 - 0.15 / 2  # front face of the upper bar of the gate at x = 10
    assert info["truth_points"][0, 0] == pytest.approx(expected, abs=1e-3)
    assert obs["lidar"]["points"][0, 0] == pytest.approx(expected, abs=1e-3)
    assert info["truth_labels"][0] == LABEL_GATE
    assert obs["lidar"]["mask"][0] == 1


def test_ray_down_hits_the_ground_and_ray_up_misses():
    env = one_ray_env(elevation_deg=-30.0, start=(0.0, 0.0, 3.0, 0.0))
    _, info = env.reset(seed=0)
    assert info["truth_labels"][0] == LABEL_BACKGROUND
    assert np.linalg.norm(info["truth_points"][0]) == pytest.approx(3.0 / math.sin(math.radians(30)), rel=1e-3)
    env = one_ray_env(elevation_deg=30.0, start=(0.0, 0.0, 3.0, 0.0))
    obs, info = env.reset(seed=0)
    assert info["truth_labels"][0] == LABEL_NONE
    assert obs["lidar"]["mask"][0] == 0 and not obs["lidar"]["points"][0].any()


def test_rival_drone_is_labelled_drone():
    env = one_ray_env(start=(0.0, 0.0, 5.0, 0.0), rival=True)
    env.reset(seed=0)
    world = env.world
    world.reset_drone(1, (4.0, 0.0, 5.0), 0.0, spinning=True)  # 4 m ahead of the sensor
    dist, labels, _ = world.cast()
    scan = scan_from_hits(dist, labels, env._dirs32, env.lidar_params, np.random.default_rng(0))
    assert scan.truth_labels[0] == LABEL_DRONE
    assert scan.truth_points[0, 0] == pytest.approx(4.0 - 0.15, abs=1e-3)  # front face of the 0.3 m body


def test_full_scan_labels_match_bodies_and_points_are_body_frame():
    env = make_env("soccer_easy", noise=False)
    obs, info = env.reset(seed=0)
    labels = info["truth_labels"]
    assert set(np.unique(labels)) <= {LABEL_NONE, LABEL_BACKGROUND, LABEL_GATE}
    hit = labels >= 0
    np.testing.assert_array_equal(obs["lidar"]["mask"].astype(bool), hit)
    ranges = np.linalg.norm(info["truth_points"][hit], axis=1)
    assert ranges.min() >= 0.3 - 1e-6 and ranges.max() <= 40.0 + 1e-6


def test_noise_model_statistics_and_seeding():
    from uav_torchrl.params import build

    params = build(LidarParams, {"noise": {"range_sigma": 0.05, "dropout": 0.1, "spurious": 0.01}})
    dist = np.full(200_000, 10.0)
    noisy, mask = apply_range_noise(dist, params, np.random.default_rng(0))
    kept = mask & (np.abs(noisy - 10.0) < 0.5)
    assert np.std(noisy[kept] - 10.0) == pytest.approx(0.05, rel=0.05)
    assert 1 - mask.mean() == pytest.approx(0.1 * (1 - 0.01), abs=0.005)
    again, _ = apply_range_noise(dist, params, np.random.default_rng(0))
    np.testing.assert_array_equal(noisy, again)
    misses = np.full(100_000, np.inf)
    _, spurious = apply_range_noise(misses, params, np.random.default_rng(1))
    assert spurious.mean() == pytest.approx(0.01, abs=0.002)
