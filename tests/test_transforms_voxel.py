"""VoxelDownsample / voxel_downsample: Open3D parity, padding, subsampling, batching, specs, env use."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Binary, Unbounded
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from transforms import VoxelDownsample, voxel_downsample
from transforms._sampling import farthest_point_sample
from transforms.testing import RandomCloudEnv


def _cloud(n, seed=0, dtype=torch.float32, scale=(20.0, 10.0, 3.0)):
    g = torch.Generator().manual_seed(seed)
    return (torch.rand(n, 3, generator=g, dtype=dtype) - 0.5) * torch.tensor(scale, dtype=dtype)


def _sorted_rows(a: np.ndarray) -> np.ndarray:
    return a[np.lexsort(np.round(a, 9).T[::-1])]


@pytest.mark.parametrize("voxel_size", [0.1, 0.37, 1.0])
def test_centroids_equal_open3d_float64(voxel_size):
    o3d = pytest.importorskip("open3d", exc_type=ImportError)  # also when its system libraries are missing
    pts = _cloud(20_000, seed=1, dtype=torch.float64)
    mask = torch.rand(len(pts), generator=torch.Generator().manual_seed(2)) > 0.2
    garbage = pts.clone()
    garbage[~mask] = float("nan")  # masked-out entries may hold anything
    out, out_mask = voxel_downsample(garbage, mask, voxel_size, max_points=len(pts), origin=None)
    ours = out[out_mask].numpy()
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[mask].numpy()))
    ref = np.asarray(cloud.voxel_down_sample(voxel_size).points)
    assert ours.shape == ref.shape
    np.testing.assert_allclose(_sorted_rows(ours), _sorted_rows(ref), rtol=0, atol=1e-12)


def test_fixed_origin_grid_by_hand():
    pts = torch.tensor([[0.01, 0.01, 0.01], [0.09, 0.09, 0.09], [0.11, 0.05, 0.05], [-0.05, 0.0, 0.0]])
    out, mask = voxel_downsample(pts, None, voxel_size=0.1, max_points=4, origin=(0.0, 0.0, 0.0))
    assert mask.tolist() == [True, True, True, False]
    # ascending voxel key (x-major): voxel x=-1, then (0,0,0), then (1,0,0); then zero padding
    expected = torch.tensor([[-0.05, 0.0, 0.0], [0.05, 0.05, 0.05], [0.11, 0.05, 0.05], [0.0, 0.0, 0.0]])
    torch.testing.assert_close(out, expected)


def test_fixed_origin_is_stable_where_open3d_anchoring_is_not():
    pair = torch.tensor([[0.01, 0.01, 0.01], [0.09, 0.09, 0.09]])
    for shift in (0.0, 0.005, -0.009):  # the same voxel [0, 0.1)^3 of the fixed grid, frame after frame
        _, m = voxel_downsample(pair + shift, None, 0.1, 4, origin=(0.0, 0.0, 0.0))
        assert int(m.sum()) == 1
    # origin=None anchors the grid at min bound - half a voxel (Open3D): -0.04, which splits the pair
    _, m = voxel_downsample(pair, None, 0.1, 4, origin=None)
    assert int(m.sum()) == 2


def test_padding_and_mask():
    pts = _cloud(50, seed=3)
    mask = torch.zeros(50, dtype=torch.bool)
    mask[:10] = True
    out, out_mask = voxel_downsample(pts, mask, voxel_size=100.0, max_points=8, origin=None)  # one voxel
    assert out.shape == (8, 3) and out_mask.shape == (8,) and out_mask.dtype == torch.bool
    assert out_mask.tolist() == [True] + [False] * 7
    torch.testing.assert_close(out[0], pts[:10].mean(0))
    assert torch.all(out[1:] == 0)


def test_all_invalid_and_empty():
    pts = _cloud(30)
    out, m = voxel_downsample(pts, torch.zeros(30, dtype=torch.bool), 0.5, 16)
    assert out.shape == (16, 3) and not m.any() and torch.all(out == 0)
    out, m = voxel_downsample(torch.zeros(2, 0, 3), None, 0.5, 4)
    assert out.shape == (2, 4, 3) and m.shape == (2, 4) and not m.any()


@pytest.mark.parametrize("mode", ["fps", "random"])
def test_subsample_deterministic_subset(mode):
    pts = _cloud(3000, seed=4)
    full, full_m = voxel_downsample(pts, None, 0.5, 10_000, subsample=mode)
    a, am = voxel_downsample(pts, None, 0.5, 64, subsample=mode, seed=7)
    b, bm = voxel_downsample(pts, None, 0.5, 64, subsample=mode, seed=7)
    assert int(full_m.sum()) > 64 and am.all()
    assert torch.equal(a, b) and torch.equal(am, bm)
    # every kept point is one of the full set of centroids, none twice
    d = torch.cdist(a, full[full_m], compute_mode="donot_use_mm_for_euclid_dist")
    assert torch.all(d.min(dim=1).values < 1e-6)
    assert len(torch.unique(d.argmin(dim=1))) == 64
    c, _ = voxel_downsample(pts, None, 0.5, 64, subsample=mode, seed=8)
    assert not torch.equal(a, c)


def test_fps_covers_the_cloud_better_than_random():
    pts = _cloud(4000, seed=5)
    full, fm = voxel_downsample(pts, None, 0.4, 10_000)
    full = full[fm]
    gaps = {}
    for mode in ("fps", "random"):
        sub, _ = voxel_downsample(pts, None, 0.4, 64, subsample=mode)
        gaps[mode] = torch.cdist(full, sub).min(dim=1).values.max()
    assert gaps["fps"] < 0.8 * gaps["random"]


def test_fps_backends_agree():
    g = torch.Generator().manual_seed(6)
    pts = torch.randn(4, 200, 3, generator=g)
    valid = torch.rand(4, 200, generator=g) > 0.3
    start = valid.float().argmax(dim=1)
    a = farthest_point_sample(pts, valid, 50, start, backend="numpy")
    b = farthest_point_sample(pts, valid, 50, start, backend="torch")
    assert torch.equal(a, b)
    assert valid.gather(1, a).all()


@pytest.mark.parametrize("mode", ["fps", "random"])
@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), None])
def test_batch_dims_match_per_cloud(mode, origin):
    g = torch.Generator().manual_seed(7)
    pts = torch.randn(2, 3, 500, 3, generator=g) * 4
    mask = torch.rand(2, 3, 500, generator=g) > torch.linspace(0.0, 0.9, 6).reshape(2, 3, 1)
    out, out_m = voxel_downsample(pts, mask, 0.6, 96, origin=origin, subsample=mode, seed=3)
    assert out.shape == (2, 3, 96, 3) and out_m.shape == (2, 3, 96)
    for i in range(2):
        for j in range(3):
            o, m = voxel_downsample(pts[i, j], mask[i, j], 0.6, 96, origin=origin, subsample=mode, seed=3)
            assert torch.equal(o, out[i, j]) and torch.equal(m, out_m[i, j])
    assert out_m.sum(-1).min() < 96 <= out_m.sum(-1).max()  # both padded and subsampled clouds


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"points": torch.zeros(10, 2)}, r"points must have shape \(\.\.\., N, 3\), got \(10, 2\)"),
        ({"points": torch.zeros(10, 3), "mask": torch.ones(9, dtype=torch.bool)}, r"mask must have shape \(10,\)"),
        ({"points": torch.zeros(10, 3, dtype=torch.long)}, "floating"),
        ({"points": torch.tensor([[0.0, float("nan"), 0.0]])}, "non-finite"),
        ({"points": torch.tensor([[0.0, float("inf"), 0.0]]), "mask": torch.tensor([True])}, "non-finite"),
        ({"voxel_size": 0.0}, "voxel_size must be a finite number > 0, got 0.0"),
        ({"voxel_size": -1}, "voxel_size must be a finite number > 0, got -1"),
        ({"max_points": 0}, "max_points must be an integer >= 1, got 0"),
        ({"max_points": 2.5}, "max_points must be an integer >= 1"),
        ({"subsample": "grid"}, r"subsample must be one of \['fps', 'random'\], got 'grid'"),
        ({"origin": (0.0, 0.0)}, "origin must be 3 finite numbers"),
    ],
)
def test_bad_inputs_raise(kwargs, match):
    args = {"points": torch.zeros(10, 3), "mask": None, "voxel_size": 0.1, "max_points": 4, **kwargs}
    with pytest.raises(ValueError, match=match):
        voxel_downsample(**args)
    if set(kwargs) & {"voxel_size", "max_points", "subsample", "origin"}:
        with pytest.raises(ValueError, match=match):
            VoxelDownsample(args["voxel_size"], args["max_points"], **{k: v for k, v in kwargs.items()
                                                                        if k in ("subsample", "origin")})


def test_nan_in_masked_out_points_is_fine():
    pts = torch.tensor([[0.0, 0.0, 0.0], [float("nan")] * 3])
    out, m = voxel_downsample(pts, torch.tensor([True, False]), 0.1, 2)
    assert m.tolist() == [True, False] and torch.isfinite(out).all()


def test_transform_in_env_specs_and_reset():
    env = TransformedEnv(RandomCloudEnv(n_points=300, batch_size=(2,)), VoxelDownsample(1.0, 48))
    check_env_specs(env)
    spec = env.observation_spec["lidar"]
    assert isinstance(spec["points_ds"], Unbounded) and spec["points_ds"].shape == (2, 48, 3)
    assert isinstance(spec["mask_ds"], Binary) and spec["mask_ds"].dtype == torch.bool
    assert spec["mask_ds"].shape == (2, 48)
    td = env.reset()  # the transform must run on reset too (TorchRL's Transform._reset is a no-op)
    assert td["lidar", "points_ds"].shape == (2, 48, 3) and td["lidar", "mask_ds"].any()
    expected, _ = voxel_downsample(td["lidar", "points"], td["lidar", "mask"], 1.0, 48)
    torch.testing.assert_close(td["lidar", "points_ds"], expected)
    roll = env.rollout(3)
    assert roll["next", "lidar", "points_ds"].shape == (2, 3, 48, 3)


def test_transform_forward_custom_keys():
    t = VoxelDownsample(0.5, 16, in_keys=["pts", "valid"], out_keys=["pts_ds", "valid_ds"], subsample="random")
    pts = _cloud(400, seed=9).expand(5, 400, 3)
    td = TensorDict({"pts": pts, "valid": torch.ones(5, 400, dtype=torch.bool)}, batch_size=[5])
    out = t(td)
    assert out["pts_ds"].shape == (5, 16, 3) and out["valid_ds"].all()
    with pytest.raises(ValueError, match="in_keys must hold 2 keys"):
        VoxelDownsample(0.5, 16, in_keys=["pts"])
