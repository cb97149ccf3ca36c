"""The denoiser's quality measure, shared by its training (validation) and ``uav-bench``'s quality table:
Chamfer distance between a downsampled noisy scan and the noise-free scan downsampled the same way."""

from __future__ import annotations

import math

import torch
from transforms import voxel_downsample

VOXEL, MAX_POINTS = 0.15, 512
MIN_POINTS = 32  # scans with fewer valid points are left out of the table


def chamfer(a: torch.Tensor, am: torch.Tensor, c: torch.Tensor, cm: torch.Tensor) -> torch.Tensor:
    """Per-cloud Chamfer distance (B,): mean_a min_c |a - c|^2 + mean_c min_a |c - a|^2 over valid points.

    ``a`` (B, M, 3) with mask ``am`` (B, M); ``c`` (B, N, 3) with ``cm`` (B, N). NaN where either is empty.
    """
    d = torch.cdist(a, c).square()
    d = d.masked_fill(~cm.unsqueeze(1), math.inf).masked_fill(~am.unsqueeze(2), math.inf)
    ac = torch.where(am, d.amin(dim=2), 0.0).sum(1) / am.sum(1)
    ca = torch.where(cm, d.amin(dim=1), 0.0).sum(1) / cm.sum(1)
    out = ac + ca
    return torch.where((am.sum(1) > 0) & (cm.sum(1) > 0), out, math.nan)


def downsampled_pairs(scans, voxel: float = VOXEL, max_points: int = MAX_POINTS, seed: int = 0):
    """(noisy_ds, noisy_mask, clean_ds, clean_mask) of a scan TensorDict (keys of the scan dataset)."""
    p, m = voxel_downsample(scans["points"], scans["mask"], voxel, max_points, subsample="random", seed=seed)
    truth = scans["truth_labels"] >= 0
    c, cm = voxel_downsample(scans["truth_points"], truth, voxel, max_points, subsample="random", seed=seed)
    return p, m, c, cm
