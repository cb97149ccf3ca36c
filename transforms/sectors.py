"""``ObstacleSectors``: the nearest segmented obstacle per bearing sector, a vector an MLP reads directly."""

from __future__ import annotations

import math
from typing import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Composite

from ._base import CloudTransform
from ._checks import check_keys

OBSTACLE_CLASS = 3  # the obstacle class of the shipped segment_obstacles.pt (background, gate, drone, obstacle)


def obstacle_sectors(points: torch.Tensor, labels: torch.Tensor, mask: torch.Tensor, classes: Sequence[int] = (OBSTACLE_CLASS,),
                     sectors: int = 9, fov_deg: float = 90.0, range_m: float = 15.0) -> torch.Tensor:
    """Nearness of the closest point of ``classes`` in each of ``sectors`` equal bearing sectors.

    In: ``points`` (..., M, 3) in the sensor frame (x forward, y left), ``labels`` (..., M) int class ids,
    ``mask`` (..., M) bool validity. The sectors split the horizontal field of view ``fov_deg`` (centred on
    x) from right to left; a point's distance is its horizontal range ``hypot(x, y)``. Out: (..., sectors)
    float in [0, 1]: ``1 - d / range_m`` for the nearest such point, 0 where a sector has none within
    ``range_m`` (so "nothing there" and "far away" read the same, and a closer obstacle reads larger).
    Fixed shapes and no data-dependent sizes: the same ops run in the env and in an exported program.
    """
    x, y = points[..., 0], points[..., 1]
    distance = torch.hypot(x, y)
    bearing = torch.atan2(y, x)
    half = math.radians(fov_deg) / 2
    index = ((bearing + half) / (2 * half) * sectors).floor().long().clamp(0, sectors - 1)
    wanted = torch.isin(labels, torch.tensor(list(classes), device=labels.device))
    inside = mask & wanted & (bearing.abs() <= half) & (distance < range_m)
    nearness = torch.where(inside, 1.0 - distance / range_m, 0.0)
    one_hot = index.unsqueeze(-1) == torch.arange(sectors, device=points.device)
    return torch.where(one_hot, nearness.unsqueeze(-1), 0.0).amax(dim=-2)


class ObstacleSectors(CloudTransform):
    """The nearest obstacle per bearing sector of a segmented cloud (``obstacle_sectors`` as a transform).

    In: ``in_keys = [points (..., M, 3), labels (..., M) int, mask (..., M) bool]``, default the
    denoised cloud, the segmentation's labels and the downsampled validity mask. Out: ``out_keys =
    [sectors (..., K)]``, default ``("lidar", "sectors")``, in [0, 1] (``Bounded`` spec). The policy
    reads it beside the state with ``model.sectors=K``. ``classes`` are the label ids that count
    (default the obstacle class 3 of ``segment_obstacles.pt``); ``fov_deg`` should be the LiDAR's
    horizontal field of view.
    """

    def __init__(self, sectors: int = 9, fov_deg: float = 90.0, range_m: float = 15.0,
                 classes: Sequence[int] = (OBSTACLE_CLASS,), in_keys=None, out_keys=None):
        if isinstance(sectors, bool) or not isinstance(sectors, int) or sectors < 1:
            raise ValueError(f"ObstacleSectors: sectors must be a positive integer, got {sectors!r}")
        if not 0 < float(fov_deg) <= 360:
            raise ValueError(f"ObstacleSectors: fov_deg must be in (0, 360], got {fov_deg!r}")
        if not float(range_m) > 0:
            raise ValueError(f"ObstacleSectors: range_m must be > 0, got {range_m!r}")
        classes = tuple(classes)
        if not classes or not all(isinstance(c, int) and not isinstance(c, bool) and c >= 0 for c in classes):
            raise ValueError(f"ObstacleSectors: classes must be non-empty non-negative class ids, got {list(classes)}")
        if in_keys is None:
            in_keys = [("lidar", "points_dn"), ("lidar", "labels"), ("lidar", "mask_ds")]
        if out_keys is None:
            out_keys = [("lidar", "sectors")]
        super().__init__(in_keys=check_keys("in_keys", in_keys, 3), out_keys=check_keys("out_keys", out_keys, 1))
        self.sectors, self.fov_deg, self.range_m, self.classes = sectors, float(fov_deg), float(range_m), classes

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        points = self._get(tensordict, self.in_keys[0])
        if points is None:
            return tensordict
        labels, mask = self._get(tensordict, self.in_keys[1]), self._get(tensordict, self.in_keys[2])
        tensordict.set(self.out_keys[0], obstacle_sectors(points, labels, mask.bool(), self.classes, self.sectors,
                                                          self.fov_deg, self.range_m))
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = self._in_spec(observation_spec, self.in_keys[0])
        shape = (*spec.shape[:-2], self.sectors)
        observation_spec[self.out_keys[0]] = Bounded(0.0, 1.0, shape=torch.Size(shape), dtype=spec.dtype, device=spec.device)
        return observation_spec

    def extra_repr(self) -> str:
        return f"sectors={self.sectors}, fov_deg={self.fov_deg}, range_m={self.range_m}, classes={list(self.classes)}"
