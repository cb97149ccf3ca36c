"""Per-core timings of the tensor functions, and of VoxelDownsample / GroundRemoval against Open3D.

``bench_transforms()`` returns one row per case::

    {"name", "median_ms", "points", "batch", "params"}                  # torch only
    + {"baseline", "baseline_median_ms", "ratio"}                        # vs Open3D, same run

``ratio`` is ``baseline_median_ms / median_ms`` (> 1: ours is faster). Open3D is a test/benchmark
dependency only, imported lazily here; without it the comparison rows carry ``baseline=None``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import torch

from .ground import ransac_ground_mask
from .noise import lidar_noise
from .testing import plane_and_boxes
from .voxel import voxel_downsample

__all__ = ["bench_transforms"]


def _median_ms(fn: Callable[[], object], repeats: int, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def _scan(n: int, batch: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """A LiDAR-like scan: ground + boxes, ~10% missed rays (zeros), float32."""
    clouds, masks = [], []
    for b in range(batch):
        pts, _ = plane_and_boxes(n - n // 4, n // 4 + 4, seed=seed + b, dtype=torch.float32)
        pts = pts[:n]
        mask = torch.rand(n, generator=torch.Generator().manual_seed(seed + b)) > 0.1
        clouds.append(torch.where(mask.unsqueeze(-1), pts, 0.0))
        masks.append(mask)
    return torch.stack(clouds).squeeze(0), torch.stack(masks).squeeze(0)


def _open3d():
    try:
        import open3d as o3d  # noqa: PLC0415 - optional, benchmark-only dependency
    except ImportError:
        return None
    return o3d


def bench_transforms(repeats: int = 20, big_points: int = 100_000, seed: int = 0) -> list[dict]:
    """Time each tensor function at default sizes on one CPU thread; compare with Open3D.

    Cases: LidarNoise, VoxelDownsample (fps and random subsample) and GroundRemoval on a
    1,024-point scan (single and a batch of 16), then VoxelDownsample vs Open3D
    ``voxel_down_sample`` and GroundRemoval vs ``segment_plane`` on ``big_points`` points.
    Restores the previous torch thread count afterwards.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _run(repeats, big_points, seed)
    finally:
        torch.set_num_threads(threads)


def _run(repeats: int, big_points: int, seed: int) -> list[dict]:
    rows: list[dict] = []

    def add(name, fn, points, batch, params, baseline=None, baseline_fn=None):
        row = {"name": name, "median_ms": _median_ms(fn, repeats), "points": points, "batch": batch,
               "params": params}
        if baseline is not None:
            base_ms = _median_ms(baseline_fn, repeats) if baseline_fn is not None else None
            row["baseline"] = baseline if baseline_fn is not None else None
            row["baseline_median_ms"] = base_ms
            row["ratio"] = base_ms / row["median_ms"] if base_ms is not None else None
        rows.append(row)

    gen = torch.Generator().manual_seed(seed)
    for batch in (1, 16):
        pts, mask = _scan(1024, batch, seed)
        tag = f"[1024 pts x {batch}]"
        add(f"lidar_noise{tag}", lambda: lidar_noise(pts, mask, generator=gen), 1024, batch, {})
        for mode in ("fps", "random"):
            params = {"voxel_size": 0.5, "max_points": 256, "subsample": mode}
            add(f"voxel_downsample/{mode}{tag}", lambda p=params: voxel_downsample(pts, mask, **p), 1024, batch, params)
        params = {"distance_threshold": 0.1, "iterations": 64}
        add(f"ransac_ground_mask{tag}", lambda: ransac_ground_mask(pts, mask, **params), 1024, batch, params)

    o3d = _open3d()
    big, _ = plane_and_boxes(big_points * 4 // 5, big_points // 5, seed=seed, dtype=torch.float64)
    big32 = big.float()
    cloud = None
    if o3d is not None:
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(big.numpy()))
        o3d.utility.random.seed(seed)
    n = len(big)
    vs = 0.1
    params = {"voxel_size": vs, "max_points": n, "origin": None}
    add(f"voxel_downsample[{n} pts] vs open3d", lambda: voxel_downsample(big32, None, **params), n, 1, params,
        "open3d.voxel_down_sample", (lambda: cloud.voxel_down_sample(vs)) if cloud is not None else None)
    params = {"distance_threshold": 0.1, "iterations": 64}
    add(f"ransac_ground_mask[{n} pts] vs open3d", lambda: ransac_ground_mask(big32, None, **params), n, 1, params,
        "open3d.segment_plane",
        (lambda: cloud.segment_plane(0.1, 3, 64)) if cloud is not None else None)
    return rows


def format_rows(rows: list[dict]) -> str:
    """A plain-text table of ``bench_transforms`` rows."""
    lines = [f"{'name':48s} {'median_ms':>10s} {'baseline_ms':>12s} {'ratio':>7s}"]
    for r in rows:
        base = r.get("baseline_median_ms")
        ratio = r.get("ratio")
        lines.append(
            f"{r['name']:48s} {r['median_ms']:10.3f} "
            f"{(f'{base:.3f}' if base is not None else '-'):>12s} {(f'{ratio:.2f}x' if ratio else '-'):>7s}"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    print(format_rows(bench_transforms()))
