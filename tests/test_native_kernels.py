"""The compiled kernels of the per-step path (transforms/_kernels.c): the same results as the numpy/torch
code they replace, and a clean fallback to that code when they cannot be built or are switched off."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from transforms import ScoreDenoise, score_denoise
from transforms import _native
from transforms.knn import knn_graph
from transforms.testing import scan_grid

ROOT = Path(__file__).resolve().parents[1]
HAVE_CC = shutil.which(os.environ.get("CC", "cc").split()[0]) is not None

pytestmark = pytest.mark.skipif(not HAVE_CC or os.environ.get(_native.ENV_SWITCH) == "0",
                                reason="no C compiler here, or the kernels are switched off")


def _scan(valid_fraction: float, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`scan_grid` in the denoiser's graph space (columns share an azimuth: ties in the azimuth sort),
    with some exact duplicate points (distance ties inside the window)."""
    pts, mask = scan_grid(valid_fraction, seed)
    pts[0, 1::7] = pts[0, 0::7][: pts[0, 1::7].shape[0]]
    return ScoreDenoise.pretrained().model.graph_space(pts), mask


def test_kernels_build_and_load_where_a_compiler_exists():
    assert _native.status() == "loaded"
    assert _native.library() is not None


@pytest.mark.parametrize("valid_fraction", [0.05, 0.7, 1.0])
@pytest.mark.parametrize("k, window", [(8, 64), (1, 16), (5, 9)])
def test_compiled_window_knn_gives_the_numpy_searchs_indices_bit_for_bit(valid_fraction, k, window):
    """Every row, invalid points' rows included, for one cloud and a batch (ties in the azimuth sort and
    in the distances included)."""
    clouds = [_scan(valid_fraction, seed=s) for s in (1, 2)]
    pts, mask = torch.cat([c[0] for c in clouds]), torch.cat([c[1] for c in clouds])
    for p, msk in [(pts[:1], mask[:1]), (pts, mask)]:
        fast = knn_graph(p, msk, k, window)
        with _native.switched_off():
            ref = knn_graph(p, msk, k, window)
        assert fast.shape == ref.shape == (p.shape[0], p.shape[1], k)
        assert torch.equal(fast, ref)


def test_compiled_window_knn_rejects_sizes_out_of_range():
    p, valid = np.zeros((1, 10, 4), np.float32), np.ones((1, 10), bool)
    order = np.arange(10)[None]
    for k, w in [(0, 8), (10, 8)]:
        with pytest.raises(ValueError, match=f"k = {k}, window = {w}"):
            _native.window_knn(_native.library(), p, order, valid, k, w, True)


def test_compiled_edge_aggregation_and_neighbour_mean_equal_the_torch_ops():
    g = torch.Generator().manual_seed(0)
    n, k, w = 300, 8, 32
    y = torch.randn(n, 3 * w, generator=g)  # [neighbour | centre | another layer's part], as denoise() has
    idx = torch.randint(0, n, (n * k,), generator=g)
    ref = torch.relu(y[:, :w].index_select(0, idx).view(n, k, w).amax(dim=1) + y[:, w: 2 * w])
    assert torch.equal(_native.gather_max_add_relu(_native.library(), y, idx, k, w), ref)
    p = torch.randn(n, 3, generator=g) * 10
    ref_mean = p.index_select(0, idx).view(n, k, 3).mean(dim=1) - p
    torch.testing.assert_close(_native.neighbour_mean_offset(_native.library(), p, idx, k), ref_mean,
                               rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize("valid_fraction", [0.3, 1.0])
def test_denoising_with_and_without_the_kernels_agrees(valid_fraction):
    """The shipped denoiser on one cloud and on a batch: the same points to float rounding."""
    model = ScoreDenoise.pretrained().model
    g = torch.Generator().manual_seed(7)
    pts = torch.randn(3, 512, 3, generator=g) * torch.tensor([6.0, 6.0, 1.0]) + torch.tensor([10.0, 0.0, 1.0])
    mask = torch.rand(3, 512, generator=g) < valid_fraction
    for p, msk in [(pts[:1], mask[:1]), (pts, mask)]:
        fast = score_denoise(p, msk, model)
        with _native.switched_off():
            ref = score_denoise(p, msk, model)
        torch.testing.assert_close(fast, ref, rtol=0, atol=2e-5)
        assert torch.equal(fast[~msk], p[~msk])


def _run(code: str, **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-W", "always", "-c", code], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, env={**os.environ, "PYTHONPATH": str(ROOT), **env})


_PROBE = ("import torch; from transforms import _native, score_denoise, ScoreDenoise; "
          "out = score_denoise(torch.randn(1, 200, 3) + 8, None, ScoreDenoise.pretrained().model); "
          "print(_native.status()); print(out.shape)")


def test_without_a_compiler_the_numpy_path_runs_after_one_warning(tmp_path):
    done = _run(_PROBE, CC="false", UAV_TORCHRL_CACHE=str(tmp_path))
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0].startswith("build failed")
    assert "torch.Size([1, 200, 3])" in done.stdout
    assert done.stderr.count("compiled kernels unavailable") == 1
    assert not list(tmp_path.glob("*.so"))  # no half-built library left behind


def test_switched_off_by_the_environment_and_cached_once_built(tmp_path):
    off = _run(_PROBE, UAV_TORCHRL_NATIVE="0", UAV_TORCHRL_CACHE=str(tmp_path))
    assert off.returncode == 0 and off.stdout.startswith("switched off"), off.stderr
    assert not list(tmp_path.iterdir())
    first = _run(_PROBE, UAV_TORCHRL_CACHE=str(tmp_path))
    assert first.returncode == 0 and first.stdout.startswith("loaded"), first.stderr
    built = list(tmp_path.glob("kernels-*.so"))
    assert len(built) == 1
    stamp = built[0].stat().st_mtime_ns
    again = _run(_PROBE, UAV_TORCHRL_CACHE=str(tmp_path), CC="false")  # no compiler needed: the cached build
    assert again.returncode == 0 and again.stdout.startswith("loaded"), again.stderr
    assert built[0].stat().st_mtime_ns == stamp


def test_chain_benchmark_times_the_chain_with_and_without_the_kernels_side_by_side():
    from omegaconf import OmegaConf

    from uav_torchrl.bench.chain_speed import bench_chain

    chain = OmegaConf.to_container(OmegaConf.load(ROOT / "conf/transforms/full.yaml"))["transforms"]
    rows = bench_chain({}, chain, frames=4, warmup=1)
    names = [r["name"] for r in rows]
    assert names[:3] == ["chain stage 1: VoxelDownsample", "chain stage 2: ScoreDenoise",
                         "chain stage 3: PointSegmentation"]
    assert names[3].startswith("chain total") and names[4] == "chain total, kernels switched off"
    assert all(r["median"] > 0 for r in rows)
    assert "compiled kernels" in rows[3]["notes"] and "x the time with the kernels" in rows[4]["notes"]
    assert len(bench_chain({}, chain, frames=2, warmup=0, compare_kernels=False)) == 4


@pytest.mark.parametrize("spread_m", [4.0, 30.0])
def test_compiled_local_moments_equal_the_float64_moments_and_the_torch_pass_to_its_rounding(spread_m):
    """The C loop sums about each query in double: it agrees with the float64 matmul form to float32
    rounding, where the float32 matmul form (the path without the kernels) loses ~1e-4 at range."""
    from transforms.segnet import local_moments

    g = torch.Generator().manual_seed(3)
    pts, mask = torch.randn(3, 300, 3, generator=g) * spread_m, torch.rand(3, 300, generator=g) < 0.75
    pts = torch.where(mask.unsqueeze(-1), pts, 0.0)
    queries = torch.cat([pts[:, 7:60], torch.full((3, 2, 3), 500.0)], dim=1)  # two queries with no neighbour
    fast = local_moments(pts, mask, (1.0, 3.0), queries=queries)
    one = local_moments(pts[1:2], mask[1:2], (1.0, 3.0), queries=queries[1:2])
    with _native.switched_off():
        exact = local_moments(pts.double(), mask, (1.0, 3.0), queries=queries.double())
        single = local_moments(pts, mask, (1.0, 3.0), queries=queries)
    assert fast.dtype == torch.float32 and fast.shape == (3, 55, 20)
    torch.testing.assert_close(fast.double(), exact, rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(fast, single, rtol=1e-3, atol=1e-3)
    torch.testing.assert_close(one, fast[1:2])
