"""LiDAR measurement noise for augmentation and domain randomisation (batched, seedable)."""

from __future__ import annotations

from typing import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite

from ._base import CloudTransform, mask_spec, unbounded_spec
from ._checks import check_cloud, check_int_at_least, check_keys, check_non_negative, check_probability

__all__ = ["LidarNoise", "lidar_noise", "lidar_range_noise"]


def _check_ranges(range_min, range_max):
    range_min = check_non_negative("range_min", range_min)
    range_max = check_non_negative("range_max", range_max)
    if range_max <= range_min:
        raise ValueError(f"range_max must be > range_min, got range_min={range_min}, range_max={range_max}")
    return range_min, range_max


def _check_directions(directions: torch.Tensor | None, points: torch.Tensor) -> torch.Tensor | None:
    """Unit ray directions broadcastable to ``points`` (e.g. (N, 3) for every cloud)."""
    if directions is None:
        return None
    if not isinstance(directions, torch.Tensor) or directions.ndim < 2 or directions.shape[-1] != 3:
        shape = tuple(directions.shape) if isinstance(directions, torch.Tensor) else type(directions)
        raise ValueError(f"directions must be a tensor of shape (N, 3) or (..., N, 3), got {shape}")
    try:
        torch.broadcast_shapes(directions.shape, points.shape)
    except RuntimeError:
        raise ValueError(
            f"directions of shape {tuple(directions.shape)} do not broadcast to points of shape "
            f"{tuple(points.shape)}; give one direction per ray, (N, 3) or (..., N, 3)"
        ) from None
    directions = directions.to(device=points.device, dtype=points.dtype)
    norm = directions.norm(dim=-1, keepdim=True)
    if not bool(torch.isfinite(directions).all()) or bool((norm == 0).any()):
        raise ValueError("directions must be finite and non-zero (one ray direction per point)")
    return directions / norm


def lidar_range_noise(
    ranges: torch.Tensor,
    hit: torch.Tensor,
    range_sigma: float = 0.03,
    dropout: float = 0.01,
    spurious: float = 0.002,
    range_min: float = 0.3,
    range_max: float = 40.0,
    spurious_on_misses: bool = True,
    generator: torch.Generator | Sequence[torch.Generator] | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The LiDAR noise model on ranges along known rays: the one law of the project (``lidar_noise`` applies
    it to points, the race env to its ray casts).

    Per ray, in this order (each step's random draw taken from ``generator`` in this order):

    1. spurious return, with probability ``spurious``: the range is replaced by one drawn uniformly in
       ``[range_min, r]`` (``r`` the true range clipped to ``[range_min, range_max]``: something, dust or a
       stray echo, in front of the true hit); a ray without a hit gets one uniform in ``[range_min,
       range_max]`` if ``spurious_on_misses`` (its direction is known), else none;
    2. range noise: ``r += range_sigma * N(0, 1)``;
    3. out of range: a return whose noisy range leaves ``[range_min, range_max]`` is dropped, as the sensor
       would not report it;
    4. dropout, with probability ``dropout``: the return is lost.

    Args:
        ranges: (...) float true ranges (any value where ``hit`` is False); hit: (...) bool.
        generator: one ``torch.Generator``, or one per row of the first dim (a batch of sensors, each with
            its own stream: row ``i`` then gets exactly what a call on row ``i`` alone with its generator gets).
    Returns:
        ``(noisy, valid, spur)``: noisy ranges (the input range where a hit is untouched, meaningless where
        not ``valid``), the returns the sensor reports, and which of them are spurious.
    """
    dt, dev, shape = ranges.dtype, ranges.device, ranges.shape
    per_row = generator is not None and not isinstance(generator, torch.Generator)
    if per_row and (ranges.ndim == 0 or len(generator) != shape[0]):
        raise ValueError(f"generator: give one torch.Generator or one per row of ranges' first dim "
                         f"({shape[0] if ranges.ndim else 'none'}), got {len(generator)}")

    def draw(fn):
        if not per_row:
            return fn(shape, generator=generator, dtype=dt, device=dev)
        return torch.stack([fn(shape[1:], generator=g, dtype=dt, device=dev) for g in generator])

    def rand():
        return draw(torch.rand)

    valid = hit.clone()
    noisy = ranges
    spur = torch.zeros_like(hit)
    if spurious > 0:
        can = torch.ones_like(hit) if spurious_on_misses else hit
        spur = (rand() < spurious) & can
        upper = torch.where(hit, ranges.clamp(range_min, range_max), torch.full_like(ranges, range_max))
        noisy = torch.where(spur, range_min + rand() * (upper - range_min), noisy)
        valid = valid | spur
    if range_sigma > 0:
        noisy = noisy + range_sigma * draw(torch.randn)
    valid = valid & (noisy >= range_min) & (noisy <= range_max)
    if dropout > 0:
        valid = valid & (rand() >= dropout)
    return noisy, valid, spur


def lidar_noise(
    points: torch.Tensor,
    mask: torch.Tensor | None = None,
    range_sigma: float = 0.03,
    dropout: float = 0.01,
    spurious: float = 0.002,
    range_min: float = 0.3,
    range_max: float = 40.0,
    directions: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Corrupt a LiDAR scan like a real sensor would: range noise, dropouts and spurious returns, by
    :func:`lidar_range_noise` (the model, step by step) along each point's ray.

    A missed ray (``mask == False``, stored as zeros) has no known direction, so it can only get a spurious
    return when ``directions`` gives the rays' unit directions (then its range is uniform in ``[range_min,
    range_max]`` and it becomes valid); without ``directions`` only valid rays (with a non-zero range) get
    spurious returns. The noise is purely radial (along the point's own direction).

    Args:
        points: (..., N, 3) float, sensor frame (rays start at the origin); any leading batch dims.
        mask: (..., N) bool validity, or ``None`` for all valid.
        range_sigma: std of the range noise (>= 0), in the units of ``points``.
        dropout, spurious: per-ray probabilities in [0, 1].
        range_min, range_max: the sensor's range window, ``0 <= range_min < range_max``.
        directions: optional ray directions, (N, 3) or broadcastable to ``points``.
        generator: a ``torch.Generator`` on the points' device, for reproducible noise.

    Returns:
        ``(points, mask)`` of the input shapes; every invalid point is zero.
    """
    range_sigma = check_non_negative("range_sigma", range_sigma)
    dropout = check_probability("dropout", dropout)
    spurious = check_probability("spurious", spurious)
    range_min, range_max = _check_ranges(range_min, range_max)
    mask = check_cloud(points, mask)
    directions = _check_directions(directions, points)

    dt, dev = points.dtype, points.device
    r = points.norm(dim=-1)
    has_hit = mask & (r > 0)
    new_range, valid, spur = lidar_range_noise(r, has_hit, range_sigma, dropout, spurious, range_min, range_max,
                                               directions is not None, generator)
    # Keep a valid, untouched point bit-identical: scale it by new_range / r (exactly 1 without noise).
    scale = torch.where(has_hit, new_range / torch.where(has_hit, r, torch.ones_like(r)), torch.zeros_like(r))
    out = points * scale.unsqueeze(-1)
    if bool(spur.any()):
        ray = directions if directions is not None else points / r.clamp_min(1e-12).unsqueeze(-1)
        out = torch.where(spur.unsqueeze(-1), ray * new_range.unsqueeze(-1), out)
    out = torch.where(valid.unsqueeze(-1), out, torch.zeros((), dtype=dt, device=dev))
    return out, valid


class LidarNoise(CloudTransform):
    """Random LiDAR corruption (range noise, dropout, spurious returns) as a TorchRL transform.

    In: ``in_keys = [points, mask]``, default ``[("lidar", "points"), ("lidar", "mask")]``, of shapes
    (..., N, 3) float and (..., N) bool. Out: ``out_keys``, by default the same keys (in place),
    with the same shapes; dropped and missed rays are zeros with mask False. See
    :func:`lidar_noise` for the noise model. ``directions`` (an (N, 3) tensor of the rays' unit
    directions, kept as a buffer) lets missed rays get spurious returns too.

    The transform owns a ``torch.Generator`` per device, seeded with ``seed`` (``set_seed`` to
    reseed), and draws fresh noise at every step and reset. Copies made for worker processes
    (e.g. ``ParallelEnv``) start from the same seed: call ``set_seed`` with a per-worker seed.
    The output specs are ``Unbounded`` (points) and bool ``Binary`` (mask) of the input shapes.
    """

    def __init__(
        self,
        range_sigma: float = 0.03,
        dropout: float = 0.01,
        spurious: float = 0.002,
        range_min: float = 0.3,
        range_max: float = 40.0,
        in_keys=None,
        out_keys=None,
        directions: torch.Tensor | None = None,
        seed: int = 0,
    ):
        self.range_sigma = check_non_negative("range_sigma", range_sigma)
        self.dropout = check_probability("dropout", dropout)
        self.spurious = check_probability("spurious", spurious)
        self.range_min, self.range_max = _check_ranges(range_min, range_max)
        if in_keys is None:
            in_keys = [("lidar", "points"), ("lidar", "mask")]
        in_keys = check_keys("in_keys", in_keys, 2)
        out_keys = check_keys("out_keys", in_keys if out_keys is None else out_keys, 2)
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        if directions is not None:
            if not isinstance(directions, torch.Tensor) or directions.ndim < 2 or directions.shape[-1] != 3:
                raise ValueError(f"directions must be a tensor of shape (N, 3), got {directions!r:.80}")
            directions = directions.float()
        self.register_buffer("directions", directions)
        self.set_seed(seed)

    def set_seed(self, seed: int) -> None:
        """Restart the noise streams from ``seed``."""
        self.seed = check_int_at_least("seed", seed, 0)
        self._generators: dict[torch.device, torch.Generator] = {}

    def _generator(self, device: torch.device) -> torch.Generator:
        gen = self._generators.get(device)
        if gen is None:
            gen = torch.Generator(device=device).manual_seed(self.seed)
            self._generators[device] = gen
        return gen

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        points = self._get(tensordict, self.in_keys[0])
        if points is None:
            return tensordict
        mask = self._get(tensordict, self.in_keys[1])
        pts, msk = lidar_noise(
            points, mask, self.range_sigma, self.dropout, self.spurious, self.range_min,
            self.range_max, self.directions, self._generator(points.device),
        )
        tensordict.set(self.out_keys[0], pts)
        tensordict.set(self.out_keys[1], msk)
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = self._in_spec(observation_spec, self.in_keys[0])
        if len(spec.shape) < 2 or spec.shape[-1] != 3:
            raise ValueError(f"LidarNoise: the spec of {self.in_keys[0]!r} must be (..., N, 3), got {tuple(spec.shape)}")
        observation_spec[self.out_keys[0]] = unbounded_spec(spec.shape, spec.dtype, spec.device)
        observation_spec[self.out_keys[1]] = mask_spec(spec.shape[:-1], spec.device)
        return observation_spec

    def extra_repr(self) -> str:
        return (
            f"range_sigma={self.range_sigma}, dropout={self.dropout}, spurious={self.spurious}, "
            f"range=[{self.range_min}, {self.range_max}], seed={self.seed}"
        )
