"""LiDAR scans from ray casts: the noise-free truth and the sensor's noisy returns, for one env or a batch.

The noise is the project's one LiDAR noise model, ``transforms.lidar_range_noise`` (the law the
``LidarNoise`` transform applies to recorded clouds), drawn from a ``torch.Generator`` of each env's own:
``ScanNoise.reseed`` takes its seed from the env's ``np_random`` at every reset, so a seeded env's noise is
reproducible, and env ``i`` of a batch (whose scans are noised in one call, one generator per row) draws
exactly what a single env seeded ``s + i`` draws.
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np
import torch

from transforms import lidar_range_noise

from ..sim.lidar import LidarParams


class LidarScan(NamedTuple):
    points: np.ndarray  # (R, 3) float32, noisy, body frame
    mask: np.ndarray  # (R,) bool
    truth_points: np.ndarray  # (R, 3) float32, noise-free
    truth_labels: np.ndarray  # (R,) int64


class ScanNoise:
    """One env's LiDAR noise stream: ``lidar.noise`` and a ``torch.Generator``.

    In: ``LidarParams``. ``reseed(rng)`` draws a new stream seed from ``rng`` (the env's ``numpy``
    generator; with ``lidar.noise.enabled=false`` it draws nothing and the returns are the hits, exactly).
    """

    def __init__(self, params: LidarParams):
        self.params = params
        self.generator = torch.Generator()

    def reseed(self, rng: np.random.Generator) -> None:
        if self.params.noise.enabled:
            self.generator.manual_seed(int(rng.integers(2**63)))


def scans_from_hits(dist: np.ndarray, labels: np.ndarray, dirs32: np.ndarray,
                    noises: Sequence[ScanNoise]) -> list[LidarScan]:
    """One scan per row of ``RaceWorld.cast``'s (B, R) distances (``inf`` for misses) and labels, row ``b``
    noised from ``noises[b]``'s stream (all share one ``LidarParams``); ``dirs32`` the float32
    ``ray_directions``."""
    hit = np.isfinite(dist)
    true = np.where(hit, dist, 0.0).astype(np.float32)
    truth_points = dirs32 * true[..., None]
    p = noises[0].params
    if p.noise.enabled:
        noisy, valid, _ = lidar_range_noise(torch.from_numpy(true), torch.from_numpy(hit), p.noise.range_sigma,
                                            p.noise.dropout, p.noise.spurious, p.range_min, p.range_max, True,
                                            [n.generator for n in noises])
        mask = valid.numpy()
        points = dirs32 * np.where(mask, noisy.numpy(), np.float32(0.0))[..., None]
    else:
        mask, points = hit, truth_points
    return [LidarScan(points[b], mask[b], truth_points[b], labels[b]) for b in range(len(noises))]
