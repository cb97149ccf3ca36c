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


def test_the_c_api_cast_equals_pybullet_raytestbatch_on_a_batch_of_races():
    """``sim/pybullet_rays``: the hits read through PyBullet's C API are ``pybullet.rayTestBatch``'s, ray for ray,
    over more rays than one PyBullet batch (where the Linux wheel has its symbol table, it must be in use)."""
    import platform

    from uav_torchrl.envs.batch import GateRaceBatch
    from uav_torchrl.sim import pybullet_rays
    from uav_torchrl.sim.ray_batch import RAY_BATCH, cast_segments

    batch = GateRaceBatch(24, env={"spawn": "random_segment"}, rival={"enabled": True})
    batch.reset(seed=3)
    start, end = batch.world.ray_segments(np.arange(24))
    assert len(start) > RAY_BATCH
    if pybullet_rays.status() != "loaded":  # a stripped or non-ELF PyBullet: the casts use rayTestBatch
        assert platform.system() != "Linux" or "symbol table" in pybullet_rays.status(), pybullet_rays.status()
        pytest.skip(pybullet_rays.status())
    for _ in range(2):  # the first cast is the one checked against rayTestBatch, the second is not
        direct = pybullet_rays.cast(batch.world.client, start, end, 0, RAY_BATCH)
        with pybullet_rays.switched_off():
            body, frac = cast_segments(batch.world.client, start, end)
        assert direct is not None
        np.testing.assert_array_equal(direct[0], body)
        np.testing.assert_array_equal(direct[1], frac)
        assert (body >= 0).mean() > 0.2 and (body == -1).any()
        start, end = start[::-1].copy(), end[::-1].copy()
    with pybullet_rays.switched_off():  # the side-by-side timings' switch: every cast reads rayTestBatch's tuples
        assert pybullet_rays.cast(batch.world.client, start, end, 0, RAY_BATCH) is None
    batch.close()


def test_a_c_api_cast_that_disagrees_with_raytestbatch_leaves_the_client_on_raytestbatch():
    """The safety rule of ``sim/pybullet_rays``: a client whose first direct cast differs from the reference
    gets the reference's arrays and a warning, and is not cast through the C API again."""
    import pybullet as pb

    from uav_torchrl.sim import pybullet_rays

    if pybullet_rays.status() != "loaded":
        pytest.skip(pybullet_rays.status())
    client = pb.connect(pb.DIRECT)
    pybullet_rays.release(client)  # its handle address may be a closed client's, checked before
    try:
        box = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.5, 0.5, 0.5], physicsClientId=client)
        pb.createMultiBody(0, box, basePosition=[3, 0, 0], physicsClientId=client)
        start = np.zeros((4, 3))
        end = np.array([[10.0, 0, 0], [10, 0.2, 0], [0, 10, 0], [10, -0.3, 0.1]])
        wrong = (np.array([-1, -1, -1, -1]), np.ones(4))
        assert pybullet_rays.cast(client, start, end, 1, 16) is None  # not checked yet, and nothing to check against
        with pytest.warns(RuntimeWarning, match="rayTestBatch"):
            got = pybullet_rays.cast(client, start, end, 1, 16, reference=lambda s, e: wrong)
        assert got is wrong
        assert pybullet_rays.cast(client, start, end, 1, 16) is None
    finally:
        pybullet_rays.release(client)
        pb.disconnect(client)
