"""Denoising quality on held-out scans: Chamfer distance and time per scan, ScoreDenoise vs classical filters.

Protocol (``denoise_table``): each held-out scan is downsampled like the RL pipeline does
(``VoxelDownsample``, voxel 0.15 m, M = 512, ``subsample="random"``); the reference is the noise-free scan
downsampled the same way (same grid, same seed, so the same voxels are kept where both have them). Chamfer
distance as Luo & Hu define it: the sum of the mean SQUARED nearest-neighbour distances in both directions,
over valid points, in m^2 (no unit-sphere normalisation: scans are metric and span ~40 m), averaged over
the scans with at least ``MIN_POINTS`` valid points (mean and median). Rows: the noisy input, ScoreDenoise, statistical outlier removal, a bilateral filter; time = median
per full 512-point scan with one torch thread, as thread CPU time (robust to other processes sharing the
cores) and as wall time.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable

import torch

from transforms import ScoreDenoise, knn_graph, score_denoise

from ..models.denoise_metrics import MIN_POINTS, chamfer, downsampled_pairs

def statistical_outlier_removal(points, mask, k: int = 8, std_ratio: float = 2.0):
    """Open3D-style SOR in torch: drop points whose mean distance to their k nearest neighbours exceeds
    the cloud's mean + ``std_ratio`` * std of that quantity. Returns ``(points, new_mask)``."""
    idx = knn_graph(points, mask, k + 1)
    nb = torch.gather(points.unsqueeze(1).expand(-1, points.shape[1], -1, -1), 2,
                      idx.unsqueeze(-1).expand(-1, -1, -1, 3))
    md = (nb - points.unsqueeze(2)).norm(dim=-1).sum(2) / k  # self has distance 0
    n = mask.sum(1, keepdim=True).clamp_min(1)
    mean = torch.where(mask, md, 0.0).sum(1, keepdim=True) / n
    std = (torch.where(mask, (md - mean).square(), 0.0).sum(1, keepdim=True) / n).sqrt()
    return points, mask & (md <= mean + std_ratio * std)


def bilateral_filter(points, mask, k: int = 8, sigma_d: float = 0.3, sigma_n: float = 0.05):
    """Point-cloud bilateral filter (Fleishman-style) in torch: each point moves along its PCA normal by a
    weighted mean of its neighbours' offsets along that normal, with a spatial weight (``sigma_d``) and a
    range weight on the normal offset (``sigma_n``), so edges and outliers are not smeared."""
    idx = knn_graph(points, mask, k)
    b, m, _ = points.shape
    nb = points.reshape(-1, 3)[(idx + (torch.arange(b) * m).view(b, 1, 1)).reshape(-1)].view(b, m, k, 3)
    rel = nb - points.unsqueeze(2)
    cen = rel - rel.mean(2, keepdim=True)
    cov = cen.transpose(2, 3) @ cen
    normal = torch.linalg.eigh(cov + 1e-9 * torch.eye(3)).eigenvectors[..., 0]  # smallest eigenvalue
    h = (rel * normal.unsqueeze(2)).sum(-1)
    w = torch.exp(-rel.square().sum(-1) / (2 * sigma_d**2) - h.square() / (2 * sigma_n**2))
    shift = (w * h).sum(2) / w.sum(2).clamp_min(1e-12)
    return torch.where(mask.unsqueeze(-1), points + shift.unsqueeze(-1) * normal, points), mask


def _time_per_scan(fn: Callable, p, m, repeats: int = 40) -> tuple[float, float]:
    """(median thread CPU ms, median wall ms) per single-scan call. CPU time is what one core spends on
    it and does not count time the scheduler gave to other processes (wall time does)."""
    cpu, wall = [], []
    for r in range(repeats + 5):
        i = r % len(p)
        c0, t0 = time.thread_time(), time.perf_counter()
        fn(p[i : i + 1], m[i : i + 1])
        if r >= 5:
            cpu.append(time.thread_time() - c0)
            wall.append(time.perf_counter() - t0)
    return sorted(cpu)[len(cpu) // 2] * 1e3, sorted(wall)[len(wall) // 2] * 1e3


def denoise_table(data, denoiser: ScoreDenoise | None = None, limit: int | None = None, seed: int = 0,
                  min_points: int = MIN_POINTS) -> list[dict]:
    """Quality rows on held-out scans: ``data`` is a dataset directory (its ``val`` split is used) or a scan
    TensorDict. Scans with fewer than ``min_points`` valid points (noisy or clean) are left out: a 4-point
    scan with one spurious return would weigh as much as all others together. Each row: name,
    chamfer_m2 (mean over scans), chamfer_median_m2, chamfer_vs_noisy (ratio of means), ms_per_scan
    (thread CPU), wall_ms_per_scan, scans."""
    if isinstance(data, (str, Path)):
        from ..data import load_scans

        data = load_scans(data, "val")
    scans = data[: limit or len(data)]
    scans = scans.to_tensordict() if hasattr(scans, "to_tensordict") else scans
    torch.manual_seed(seed)
    p, m, c, cm = downsampled_pairs(scans, seed=seed)
    keep = (m.sum(1) >= min_points) & (cm.sum(1) >= min_points)
    p, m, c, cm = p[keep], m[keep], c[keep], cm[keep]
    full = m.sum(1) == m.shape[1]  # time on full 512-point scans
    denoiser = denoiser or ScoreDenoise.pretrained()
    methods: dict[str, Callable] = {
        "noisy (voxel 0.15 m, M=512)": lambda x, xm: (x, xm),
        f"ScoreDenoise (steps={denoiser.steps})": lambda x, xm: (
            score_denoise(x, xm, denoiser.model, denoiser.steps, denoiser.step_size, denoiser.decay), xm),
        "statistical outlier removal (k=8, 2 std)": statistical_outlier_removal,
        "statistical outlier removal (k=8, 3 std)": lambda x, xm: statistical_outlier_removal(x, xm, 8, 3.0),
        "bilateral filter (k=8)": bilateral_filter,
    }
    rows, base = [], None
    torch_threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for name, fn in methods.items():
            with torch.no_grad():
                out, om = fn(p, m)
                cd = chamfer(out, om, c, cm)
                cpu_ms, wall_ms = _time_per_scan(fn, p[full], m[full]) if bool(full.any()) else _time_per_scan(fn, p, m)
            value = float(torch.nanmean(cd))
            base = value if base is None else base
            rows.append({"name": name, "chamfer_m2": value, "chamfer_median_m2": float(torch.nanmedian(cd)),
                         "chamfer_vs_noisy": value / base,
                         "ms_per_scan": cpu_ms, "wall_ms_per_scan": wall_ms, "scans": int(len(p))})
    finally:
        torch.set_num_threads(torch_threads)
    return rows


def format_table(rows: list[dict]) -> str:
    lines = [f"{'method':<44} {'CD mean':>9} {'median':>8} {'vs noisy':>9} {'cpu ms':>7} {'wall ms':>8}"]
    for r in rows:
        lines.append(f"{r['name']:<44} {r['chamfer_m2']:>9.4f} {r['chamfer_median_m2']:>8.4f} {r['chamfer_vs_noisy']:>9.3f} "
                     f"{r['ms_per_scan']:>7.2f} {r['wall_ms_per_scan']:>8.2f}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """``python -m uav_torchrl.bench.denoise_quality DATASET [WEIGHTS]``: print the table."""
    import sys

    args = sys.argv[1:] if argv is None else argv
    if not args:
        raise SystemExit("usage: python -m uav_torchrl.bench.denoise_quality DATASET [WEIGHTS]")
    denoiser = ScoreDenoise.from_file(args[1]) if len(args) > 1 else None
    print(format_table(denoise_table(args[0], denoiser)))


if __name__ == "__main__":
    main()
