"""GroundRemoval / ransac_ground_mask: finds the plane, matches Open3D, batching, masks, specs, env use."""

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Binary, Unbounded
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from transforms import GroundRemoval, ransac_ground_mask
from transforms.testing import RandomCloudEnv, plane_and_boxes


def _rot_x(deg, dtype=torch.float64):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return torch.tensor([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]], dtype=dtype)


def test_finds_the_ground_plane():
    pts, ground = plane_and_boxes(6000, 2000, seed=0)
    keep, plane = ransac_ground_mask(pts, None, distance_threshold=0.1, iterations=64)
    torch.testing.assert_close(plane, torch.tensor([0.0, 0.0, 1.0, 1.5], dtype=pts.dtype), atol=2e-3, rtol=0)
    assert (~keep[ground]).float().mean() > 0.99  # ground removed
    box_above = ~ground & (pts[:, 2] > -1.5 + 0.15)
    assert keep[box_above].all()  # obstacles kept


def test_tilted_plane_and_orientation():
    pts, ground = plane_and_boxes(5000, 1000, seed=1)
    rot = _rot_x(25.0)
    keep, plane = ransac_ground_mask(pts @ rot.T, None, 0.1, 64, seed=3)
    normal = rot @ torch.tensor([0.0, 0.0, 1.0], dtype=pts.dtype)
    assert torch.dot(plane[:3], normal) > 0.9999  # normal towards the sensor (d >= 0)
    assert abs(plane[3].item() - 1.5) < 5e-3
    assert (~keep[ground]).float().mean() > 0.99


def test_matches_open3d_segment_plane():
    o3d = pytest.importorskip("open3d", exc_type=ImportError)  # also when its system libraries are missing
    pts, _ = plane_and_boxes(6000, 2000, seed=2)
    keep, plane = ransac_ground_mask(pts, None, distance_threshold=0.1, iterations=64, seed=0)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.numpy()))
    o3d.utility.random.seed(0)
    model, inliers = cloud.segment_plane(distance_threshold=0.1, ransac_n=3, num_iterations=64)
    ours, theirs = set((~keep).nonzero().squeeze(1).tolist()), set(inliers)
    assert len(ours ^ theirs) / len(ours | theirs) < 0.03
    model = torch.tensor(model, dtype=pts.dtype)
    assert abs(torch.dot(model[:3], plane[:3]).item()) > 0.999


def test_exhaustive_scoring_agrees_with_sampled():
    pts, ground = plane_and_boxes(6000, 2000, seed=4)
    a, pa = ransac_ground_mask(pts, None, 0.1, 64, score_points=None)
    b, pb = ransac_ground_mask(pts, None, 0.1, 64, score_points=1024)
    assert (a != b).float().mean() < 0.01
    torch.testing.assert_close(pa, pb, atol=2e-3, rtol=0)


def test_batch_dims_match_per_cloud_and_masks():
    clouds = [plane_and_boxes(700, 300, seed=s, dtype=torch.float32)[0][:1000] for s in range(6)]
    pts = torch.stack(clouds).reshape(2, 3, 1000, 3)
    mask = torch.rand(2, 3, 1000, generator=torch.Generator().manual_seed(0)) > 0.2
    pts = torch.where(mask.unsqueeze(-1), pts, float("nan"))  # masked-out entries are ignored
    keep, plane = ransac_ground_mask(pts, mask, 0.1, 32, seed=5)
    assert keep.shape == (2, 3, 1000) and plane.shape == (2, 3, 4)
    assert not keep[~mask].any()
    for i in range(2):
        for j in range(3):
            k, p = ransac_ground_mask(pts[i, j], mask[i, j], 0.1, 32, seed=5)
            assert torch.equal(k, keep[i, j])
            torch.testing.assert_close(p, plane[i, j])


def test_up_prior_prefers_ground_over_a_bigger_wall():
    g = torch.Generator().manual_seed(6)
    wall = torch.rand(3000, 3, generator=g, dtype=torch.float64) * torch.tensor([0.0, 20.0, 10.0]) + torch.tensor(
        [8.0, -10.0, -1.5])
    ground = torch.rand(1500, 3, generator=g, dtype=torch.float64) * torch.tensor([16.0, 20.0, 0.0]) + torch.tensor(
        [-8.0, -10.0, -1.5])
    pts = torch.cat([wall, ground])
    _, plane = ransac_ground_mask(pts, None, 0.05, 64)
    assert abs(plane[0].item()) > 0.99  # the wall x = 8 wins on inlier count
    keep, plane = ransac_ground_mask(pts, None, 0.05, 64, up=(0.0, 0.0, 2.0), max_angle_deg=20.0)
    assert plane[2].item() > 0.99 and abs(plane[3].item() - 1.5) < 1e-3
    assert not keep[3000:].any() and keep[:3000].float().mean() > 0.99


def test_degenerate_clouds_keep_their_points():
    pts = torch.randn(3, 50, 3)
    mask = torch.zeros(3, 50, dtype=torch.bool)
    mask[1, :2] = True  # 2 valid points: no plane
    mask[2, :] = True
    pts[2, :, :] = 1.0  # all the same point: every triple is degenerate
    keep, plane = ransac_ground_mask(pts, mask, 0.1, 16)
    assert torch.equal(keep, mask) and torch.all(plane == 0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"distance_threshold": 0.0}, "distance_threshold must be a finite number > 0, got 0.0"),
        ({"distance_threshold": -0.1}, "distance_threshold must be a finite number > 0"),
        ({"iterations": 0}, "iterations must be an integer >= 1, got 0"),
        ({"max_angle_deg": 120.0}, r"max_angle_deg must be in \(0, 90\], got 120.0"),
        ({"up": (0.0, 0.0, 0.0)}, "up must be a non-zero vector"),
        ({"score_points": 2}, "score_points must be an integer >= 3, got 2"),
    ],
)
def test_bad_parameters_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ransac_ground_mask(torch.zeros(10, 3), None, **kwargs)
    if "up" not in kwargs:
        with pytest.raises(ValueError, match=match):
            GroundRemoval(**kwargs)


def test_bad_inputs_raise():
    with pytest.raises(ValueError, match=r"points must have shape \(\.\.\., N, 3\), got \(3,\)"):
        ransac_ground_mask(torch.zeros(3))
    with pytest.raises(ValueError, match=r"mask must have shape \(2, 10\)"):
        ransac_ground_mask(torch.zeros(2, 10, 3), torch.ones(10, dtype=torch.bool))
    bad = torch.zeros(10, 3)
    bad[4, 1] = float("inf")
    with pytest.raises(ValueError, match=r"non-finite valid point\(s\) \(first at index \(4,\)"):
        ransac_ground_mask(bad)
    with pytest.raises(ValueError, match="out_keys must hold 1 or 2 keys"):
        GroundRemoval(out_keys=["a", "b", "c"])


def test_transform_in_env_with_plane_key():
    t = GroundRemoval(out_keys=[("lidar", "mask_ng"), ("lidar", "plane")], up=(0.0, 0.0, 1.0))
    env = TransformedEnv(RandomCloudEnv(n_points=400, batch_size=(2,)), t)
    check_env_specs(env)
    spec = env.observation_spec["lidar"]
    assert isinstance(spec["mask_ng"], Binary) and spec["mask_ng"].shape == (2, 400)
    assert isinstance(spec["plane"], Unbounded) and spec["plane"].shape == (2, 4)
    td = env.reset()  # runs on reset
    assert td["lidar", "plane"][:, 2].min() > 0.95 and torch.allclose(td["lidar", "plane"][:, 3], torch.tensor(1.5),
                                                                      atol=0.05)
    ng, m = td["lidar", "mask_ng"], td["lidar", "mask"]
    assert not (ng & ~m).any() and 0 < ng.sum() < m.sum()
    out = GroundRemoval(in_keys=["p", "m"], out_keys=["ng"])(TensorDict({"p": td["lidar", "points"],
                                                                         "m": m}, [2]))
    assert torch.equal(out["ng"], ng)
