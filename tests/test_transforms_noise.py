"""LidarNoise / lidar_noise: noise statistics, dropout, spurious returns, seeding, specs, env use."""

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Binary, Unbounded
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import check_env_specs

from transforms import LidarNoise, lidar_noise
from transforms.testing import RandomCloudEnv

N = 20_000


def _rays(n=N, seed=0, r_lo=5.0, r_hi=20.0, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    d = torch.randn(n, 3, generator=g, dtype=dtype)
    d = d / d.norm(dim=-1, keepdim=True)
    r = r_lo + (r_hi - r_lo) * torch.rand(n, generator=g, dtype=dtype)
    return d * r.unsqueeze(-1), d, r


def _gen(seed=0):
    return torch.Generator().manual_seed(seed)


def test_range_noise_std_close_to_sigma_and_radial():
    pts, d, r = _rays()
    out, mask = lidar_noise(pts, None, range_sigma=0.05, dropout=0.0, spurious=0.0, generator=_gen())
    assert mask.all()
    err = out.norm(dim=-1) - r
    assert abs(err.std().item() - 0.05) < 0.05 * 0.05  # 5% (the estimate's std is 0.5%)
    assert abs(err.mean().item()) < 4 * 0.05 / math.sqrt(N)
    cos = (out * d).sum(-1) / out.norm(dim=-1)
    assert torch.all(cos > 1 - 1e-9)  # noise only along the ray


def test_dropout_fraction_close_to_p():
    pts, _, _ = _rays()
    p = 0.2
    out, mask = lidar_noise(pts, None, range_sigma=0.0, dropout=p, spurious=0.0, generator=_gen(1))
    frac = 1 - mask.float().mean().item()
    assert abs(frac - p) < 4 * math.sqrt(p * (1 - p) / N)
    assert torch.all(out[~mask] == 0)
    assert torch.equal(out[mask], pts[mask])  # kept points untouched without range noise


def test_no_noise_is_identity():
    pts, _, _ = _rays(1000)
    mask = torch.rand(1000, generator=_gen(2)) > 0.3
    pts = torch.where(mask.unsqueeze(-1), pts, 0.0)
    out, m = lidar_noise(pts, mask, range_sigma=0.0, dropout=0.0, spurious=0.0)
    assert torch.equal(out, pts) and torch.equal(m, mask)


def test_spurious_returns_on_valid_rays_only_without_directions():
    pts, d, r = _rays()
    mask = torch.arange(N) % 2 == 0
    pts = torch.where(mask.unsqueeze(-1), pts, 0.0)
    p = 0.3
    out, m = lidar_noise(pts, mask, range_sigma=0.0, dropout=0.0, spurious=p, range_min=0.3, generator=_gen(3))
    assert torch.equal(m, mask)  # missed rays stay missed: their direction is unknown
    rng = out.norm(dim=-1)
    moved = mask & (rng < r - 1e-9)
    frac = moved.sum().item() / mask.sum().item()
    assert abs(frac - p) < 4 * math.sqrt(p * (1 - p) / mask.sum().item())
    assert torch.all(rng[moved] >= 0.3)  # in front of the true hit, within the sensor window
    cos = (out[mask] * d[mask]).sum(-1) / rng[mask]
    assert torch.all(cos > 1 - 1e-9)  # along the same ray


def test_spurious_returns_on_missed_rays_with_directions():
    _, d, _ = _rays()
    pts = torch.zeros(N, 3, dtype=torch.float64)
    mask = torch.zeros(N, dtype=torch.bool)
    p = 0.1
    out, m = lidar_noise(pts, mask, range_sigma=0.0, dropout=0.0, spurious=p, range_min=0.5, range_max=30.0,
                         directions=d * 3.0, generator=_gen(4))  # directions need not be unit length
    frac = m.float().mean().item()
    assert abs(frac - p) < 4 * math.sqrt(p * (1 - p) / N)
    rng = out[m].norm(dim=-1)
    assert rng.min() >= 0.5 and rng.max() <= 30.0
    assert abs(rng.mean().item() - 15.25) < 0.5  # uniform in [0.5, 30]
    torch.testing.assert_close(out[m] / rng.unsqueeze(-1), d[m])
    assert torch.all(out[~m] == 0)


def test_out_of_range_points_are_dropped():
    pts, _, _ = _rays(5000, r_lo=39.0, r_hi=39.9)
    out, m = lidar_noise(pts, None, range_sigma=1.0, dropout=0.0, spurious=0.0, range_max=40.0, generator=_gen(5))
    assert 0.05 < 1 - m.float().mean().item() < 0.6
    assert out[m].norm(dim=-1).max() <= 40.0 and torch.all(out[~m] == 0)


def test_seeded_and_fresh_each_call():
    pts, _, _ = _rays(500, dtype=torch.float32)
    a = lidar_noise(pts, None, generator=_gen(7))
    b = lidar_noise(pts, None, generator=_gen(7))
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    t1, t2 = LidarNoise(seed=3, in_keys=["p", "m"]), LidarNoise(seed=3, in_keys=["p", "m"])

    def td():
        return TensorDict({"p": pts.clone(), "m": torch.ones(500, dtype=torch.bool)}, [])

    first = t1(td())["p"]
    assert torch.equal(first, t2(td())["p"])  # same seed, same stream
    assert not torch.equal(first, t1(td())["p"])  # the stream advances: new noise every call
    t1.set_seed(3)
    assert torch.equal(first, t1(td())["p"])


def test_batch_dims():
    pts, _, _ = _rays(2 * 3 * 100, dtype=torch.float32)
    pts = pts.reshape(2, 3, 100, 3)
    mask = torch.rand(2, 3, 100, generator=_gen(8)) > 0.1
    out, m = lidar_noise(pts, mask, generator=_gen(9), directions=torch.randn(100, 3))
    assert out.shape == pts.shape and m.shape == mask.shape and m.dtype == torch.bool


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"dropout": 1.5}, r"dropout must be a probability in \[0, 1\], got 1.5"),
        ({"spurious": -0.1}, r"spurious must be a probability in \[0, 1\], got -0.1"),
        ({"dropout": float("nan")}, r"dropout must be a probability in \[0, 1\]"),
        ({"range_sigma": -0.01}, "range_sigma must be a finite number >= 0, got -0.01"),
        ({"range_min": 5.0, "range_max": 2.0}, "range_max must be > range_min"),
        ({"range_min": -1.0}, "range_min must be a finite number >= 0"),
    ],
)
def test_bad_parameters_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        lidar_noise(torch.zeros(4, 3), None, **kwargs)
    with pytest.raises(ValueError, match=match):
        LidarNoise(**kwargs)


@pytest.mark.parametrize(
    "points, mask, extra, match",
    [
        (torch.zeros(4, 3, 1), None, {}, r"points must have shape \(\.\.\., N, 3\)"),
        (torch.zeros(2, 4, 3), torch.ones(2, 5, dtype=torch.bool), {}, r"mask must have shape \(2, 4\)"),
        (torch.full((4, 3), float("nan")), None, {}, "non-finite valid point"),
        (torch.zeros(4, 3), None, {"directions": torch.zeros(5, 3) + 1}, "do not broadcast"),
        (torch.zeros(4, 3), None, {"directions": torch.zeros(4, 3)}, "non-zero"),
    ],
)
def test_bad_inputs_raise(points, mask, extra, match):
    with pytest.raises(ValueError, match=match):
        lidar_noise(points, mask, **extra)


def test_transform_in_env_runs_on_reset_and_specs_pass():
    base = RandomCloudEnv(n_points=128, batch_size=(3,))
    env = TransformedEnv(base, LidarNoise(seed=1))  # in place
    check_env_specs(env)
    assert isinstance(env.observation_spec["lidar", "points"], Unbounded)  # no finite box promised any more
    # dropout=1 drops every return: an all-False mask on reset proves the transform ran there
    env = TransformedEnv(RandomCloudEnv(n_points=128, batch_size=(3,)), LidarNoise(dropout=1.0))
    td = env.reset()
    assert not td["lidar", "mask"].any() and torch.all(td["lidar", "points"] == 0)
    # new keys get new specs with the parent's batch dims; the clean cloud stays
    t = LidarNoise(out_keys=[("lidar", "noisy"), ("lidar", "noisy_mask")], seed=2)
    env = TransformedEnv(RandomCloudEnv(n_points=64, batch_size=(2,)), t)
    check_env_specs(env)
    spec = env.observation_spec["lidar"]
    assert spec["noisy"].shape == (2, 64, 3) and isinstance(spec["noisy_mask"], Binary)
    td = env.reset()
    assert not torch.equal(td["lidar", "noisy"], td["lidar", "points"])


def test_range_noise_with_a_generator_per_row_matches_each_row_alone_and_checks_the_count():
    from transforms import lidar_range_noise

    ranges = torch.rand(3, 200) * 30 + 1
    hit = torch.rand(3, 200) > 0.3
    gens = [torch.Generator().manual_seed(k) for k in range(3)]
    noisy, valid, spur = lidar_range_noise(ranges, hit, 0.1, 0.05, 0.05, generator=gens)
    for k in range(3):
        one = lidar_range_noise(ranges[k], hit[k], 0.1, 0.05, 0.05, generator=torch.Generator().manual_seed(k))
        assert torch.equal(noisy[k], one[0]) and torch.equal(valid[k], one[1]) and torch.equal(spur[k], one[2])
    with pytest.raises(ValueError, match="one per row of ranges' first dim \\(3\\), got 2"):
        lidar_range_noise(ranges, hit, generator=gens[:2])
