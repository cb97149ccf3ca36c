"""LiDAR: distances to known geometry, labels of the bodies hit, the noise model."""

import math

import numpy as np
import pytest

import torch

from transforms import lidar_noise
from uav_torchrl.envs.lidar_scan import ScanNoise, scans_from_hits
from uav_torchrl.params import build
from uav_torchrl.sim.lidar import LABEL_BACKGROUND, LABEL_DRONE, LABEL_GATE, LABEL_NONE, LidarParams, ray_directions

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
    scan = scans_from_hits(dist[None], labels[None], env.lidar_directions, [env.scan_noise])[0]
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


def _noisy_ranges(dist, params, seed):
    noise = ScanNoise(params)
    noise.reseed(np.random.default_rng(seed))
    dirs = np.tile(np.array([[1.0, 0.0, 0.0]], np.float32), (dist.shape[-1], 1))
    scan = scans_from_hits(dist[None], np.zeros(dist.shape, np.int64)[None], dirs, [noise])[0]
    return scan.points[:, 0], scan.mask


def test_noise_model_statistics_and_seeding():
    params = build(LidarParams, {"noise": {"range_sigma": 0.05, "dropout": 0.1, "spurious": 0.01}})
    dist = np.full(200_000, 10.0)
    noisy, mask = _noisy_ranges(dist, params, 0)
    kept = mask & (np.abs(noisy - 10.0) < 0.5)
    assert np.std(noisy[kept] - 10.0) == pytest.approx(0.05, rel=0.05)
    assert 1 - mask.mean() == pytest.approx(0.1, abs=0.005)
    in_front = mask & (noisy < 9.5)  # a spurious return lies in front of the hit, never behind it
    assert in_front.mean() == pytest.approx(0.01 * 0.9 * (9.5 - 0.3) / (10.0 - 0.3), abs=0.002)
    assert noisy[mask].max() < 10.0 + 6 * 0.05
    again, _ = _noisy_ranges(dist, params, 0)
    np.testing.assert_array_equal(noisy, again)
    misses = np.full(100_000, np.inf)
    far, spurious = _noisy_ranges(misses, params, 1)
    assert spurious.mean() == pytest.approx(0.01 * 0.9, abs=0.002)  # a miss can return (its direction is known)
    assert far[spurious].min() >= 0.3 and far[spurious].max() <= 40.0  # anywhere in the range window


def test_the_env_noise_is_the_lidar_noise_transform_law():
    """One noise model: the env's noisy returns are ``transforms.lidar_noise`` of its truth points, with the
    rays' directions and the same generator stream; a batch's rows are each row's scan alone."""
    params = build(LidarParams, {"noise": {"range_sigma": 0.2, "dropout": 0.05, "spurious": 0.05}})
    dirs = ray_directions(params).astype(np.float32)
    rng = np.random.default_rng(3)
    dist = np.where(rng.random((3, len(dirs))) < 0.5, rng.uniform(0.5, 39.0, (3, len(dirs))), np.inf)
    labels = np.where(np.isfinite(dist), 1, -1)
    noises = [ScanNoise(params) for _ in range(3)]
    for k, n in enumerate(noises):
        n.reseed(np.random.default_rng(k))
    batch = scans_from_hits(dist, labels, dirs, noises)
    for k in range(3):
        alone = ScanNoise(params)
        alone.reseed(np.random.default_rng(k))
        one = scans_from_hits(dist[k:k + 1], labels[k:k + 1], dirs, [alone])[0]
        np.testing.assert_array_equal(batch[k].points, one.points)
        np.testing.assert_array_equal(batch[k].mask, one.mask)
        gen = torch.Generator().manual_seed(int(np.random.default_rng(k).integers(2**63)))
        points, mask = lidar_noise(torch.from_numpy(batch[k].truth_points), torch.from_numpy(np.isfinite(dist[k])),
                                   0.2, 0.05, 0.05, 0.3, 40.0, torch.from_numpy(dirs), gen)
        np.testing.assert_array_equal(mask.numpy(), batch[k].mask)
        np.testing.assert_allclose(points.numpy(), batch[k].points, atol=2e-5)
        assert 0 < (batch[k].mask != np.isfinite(dist[k])).sum()  # the noise did drop and add returns
