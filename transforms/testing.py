"""Test helpers for point-cloud transforms: a synthetic scene and a tiny TorchRL env of random scans.

Used by the tests and the benchmark; useful to anyone writing a new transform (wrap
``RandomCloudEnv`` in a ``TransformedEnv`` and run ``check_env_specs``).
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

__all__ = ["RandomCloudEnv", "plane_and_boxes", "scan_grid"]


def plane_and_boxes(
    n_ground: int,
    n_boxes: int,
    seed: int = 0,
    dtype: torch.dtype = torch.float64,
    ground_z: float = -1.5,
    half_extent: float = 15.0,
    ground_noise: float = 0.02,
) -> tuple[torch.Tensor, torch.Tensor]:
    """A ground plane ``z = ground_z`` (+ Gaussian noise) and four boxes standing on it.

    Returns ``(points, is_ground)`` of shapes (n_ground + 4 * (n_boxes // 4), 3) and (same,) bool.
    Box points lie on the box surfaces; those on a box's bottom face are ground-level too but are
    labelled False.
    """
    g = torch.Generator().manual_seed(seed)
    lo = torch.tensor([-half_extent, -half_extent, 0.0], dtype=dtype)
    ground = torch.rand(n_ground, 3, generator=g, dtype=dtype) * (-2 * lo) + lo
    ground[:, 2] = ground_z + ground_noise * torch.randn(n_ground, generator=g, dtype=dtype)
    parts, per_box = [ground], n_boxes // 4
    for _ in range(4):
        centre = (torch.rand(2, generator=g, dtype=dtype) * 2 - 1) * (0.6 * half_extent)
        size = torch.rand(3, generator=g, dtype=dtype) * 2 + 0.5
        p = torch.rand(per_box, 3, generator=g, dtype=dtype) * size
        face = torch.randint(0, 3, (per_box,), generator=g)
        p[torch.arange(per_box), face] = torch.randint(0, 2, (per_box,), generator=g).to(dtype) * size[face]
        p[:, :2] += centre - size[:2] / 2
        p[:, 2] += ground_z
        parts.append(p)
    points = torch.cat(parts)
    is_ground = torch.zeros(len(points), dtype=torch.bool)
    is_ground[:n_ground] = True
    return points, is_ground


def scan_grid(valid_fraction: float, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """A LiDAR-like sensor-frame cloud: ``(points (1, 512, 3), mask (1, 512) bool)``, 32 azimuths x 16
    elevations (each column of rays shares an azimuth), ranges uniform in [5, 20] m, each point valid with
    probability ``valid_fraction``."""
    g = torch.Generator().manual_seed(seed)
    az, el = torch.meshgrid(torch.linspace(-0.8, 0.8, 32), torch.linspace(-0.3, 0.3, 16), indexing="ij")
    r = 5 + 15 * torch.rand(32, 16, generator=g)
    pts = torch.stack([r * el.cos() * az.cos(), r * el.cos() * az.sin(), r * el.sin()], -1).reshape(1, 512, 3)
    return pts, torch.rand(1, 512, generator=g) < valid_fraction


class RandomCloudEnv(EnvBase):
    """A tiny env whose observation is a random LiDAR-like scan of fixed size.

    Observation: ``("lidar", "points")`` (*batch, N, 3) float32 in a ``Bounded`` box of half-size
    ``range_max`` (about half the rays hit a ground plane 1.5 m below the sensor, the rest hit
    random points at 1-20 m; missed rays are zeros) and ``("lidar", "mask")`` (*batch, N) bool,
    ``Binary``. Action: (*batch, 1) in [-1, 1], ignored. Reward: 0. Never done.
    """

    def __init__(self, n_points: int = 256, batch_size=(), hit_rate: float = 0.9, range_max: float = 40.0,
                 seed: int = 0, device="cpu"):
        super().__init__(device=device, batch_size=torch.Size(batch_size))
        self.n_points, self.hit_rate, self.range_max = int(n_points), float(hit_rate), float(range_max)
        bs, n = self.batch_size, self.n_points
        self.observation_spec = Composite(
            lidar=Composite(
                points=Bounded(-range_max, range_max, shape=(*bs, n, 3), dtype=torch.float32, device=device),
                mask=Binary(shape=(*bs, n), dtype=torch.bool, device=device),
                shape=bs,
                device=device,
            ),
            shape=bs,
            device=device,
        )
        self.action_spec = Bounded(-1.0, 1.0, shape=(*bs, 1), device=device)
        self.reward_spec = Unbounded(shape=(*bs, 1), device=device)
        self.full_done_spec = Composite(
            done=Categorical(2, shape=(*bs, 1), dtype=torch.bool, device=device),
            terminated=Categorical(2, shape=(*bs, 1), dtype=torch.bool, device=device),
            shape=bs,
            device=device,
        )
        self._set_seed(seed)

    def _scan(self) -> TensorDict:
        bs, n, g = self.batch_size, self.n_points, self._gen
        shape = (*bs, n)
        direction = torch.randn(*shape, 3, generator=g)
        direction = direction / direction.norm(dim=-1, keepdim=True)
        rng = 1.0 + 19.0 * torch.rand(shape, generator=g)
        down = direction[..., 2] < -0.1  # rays that reach the ground plane z = -1.5
        rng = torch.where(down & (torch.rand(shape, generator=g) < 0.5), -1.5 / direction[..., 2], rng)
        mask = (torch.rand(shape, generator=g) < self.hit_rate) & (rng <= self.range_max)
        points = torch.where(mask.unsqueeze(-1), direction * rng.unsqueeze(-1), 0.0)
        points = points.clamp(-self.range_max, self.range_max)
        lidar = TensorDict({"points": points, "mask": mask}, batch_size=bs)
        return TensorDict({"lidar": lidar}, batch_size=bs).to(self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        return self._scan().update(self.full_done_spec.zero())

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        out = self._scan().update(self.full_done_spec.zero())
        out.set("reward", self.reward_spec.zero())
        return out

    def _set_seed(self, seed: int | None) -> None:
        self._gen = torch.Generator().manual_seed(int(seed) if seed is not None else 0)

    @staticmethod
    def ray_directions(points: torch.Tensor) -> torch.Tensor:
        """Unit directions of non-zero points (a helper for LidarNoise's ``directions``)."""
        return points / points.norm(dim=-1, keepdim=True).clamp_min(math.ulp(1.0))
