"""Shared argument and input validation for the point-cloud transforms.

Every check raises ``ValueError`` with the offending value and what would be valid, and runs
before any work is done.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from ._inference import numpy_ok


def check_positive(name: str, value: float) -> float:
    """``value`` must be a finite number > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number > 0, got {value!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def check_non_negative(name: str, value: float) -> float:
    """``value`` must be a finite number >= 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number >= 0, got {value!r}") from None
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return v


def check_int_at_least(name: str, value: int, minimum: int) -> int:
    """``value`` must be an integer >= ``minimum`` (bools are refused)."""
    if isinstance(value, bool) or not hasattr(value, "__index__"):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    v = int(value.__index__())
    if v < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return v


def check_probability(name: str, value: float) -> float:
    """``value`` must be a probability in [0, 1]."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}") from None
    if not (0.0 <= v <= 1.0):  # also refuses NaN
        raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")
    return v


def check_choice(name: str, value: str, choices: Sequence[str]) -> str:
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value


def check_vector3(name: str, value, allow_none: bool = False):
    """A length-3 sequence of finite numbers (or ``None`` when allowed)."""
    if value is None:
        if allow_none:
            return None
        raise ValueError(f"{name} must be 3 finite numbers, got None")
    try:
        vals = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z), got {value!r}") from None
    if len(vals) != 3 or not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{name} must be 3 finite numbers (x, y, z), got {value!r}")
    return vals


def check_keys(name: str, keys, count: int | tuple[int, ...]) -> list:
    """``keys`` must hold ``count`` keys (``count`` may be a tuple of allowed counts)."""
    counts = (count,) if isinstance(count, int) else tuple(count)
    keys = [keys] if isinstance(keys, (str, tuple)) else list(keys)
    if len(keys) not in counts:
        want = " or ".join(str(c) for c in counts)
        raise ValueError(f"{name} must hold {want} keys, got {len(keys)}: {keys!r}")
    return keys


def check_cloud(
    points: torch.Tensor,
    mask: torch.Tensor | None,
    points_name: str = "points",
    mask_name: str = "mask",
) -> torch.Tensor:
    """Validate a fixed-size cloud and return its mask as a bool tensor.

    ``points`` must be a floating tensor of shape (..., N, 3); ``mask`` a tensor of shape (..., N)
    (bool, or integer 0/1 which is read as ``mask != 0``), or ``None`` meaning every point is valid.
    Valid points must be finite; masked-out points may hold anything.
    """
    if not isinstance(points, torch.Tensor):
        raise ValueError(f"{points_name} must be a torch.Tensor of shape (..., N, 3), got {type(points)}")
    if points.ndim < 2 or points.shape[-1] != 3:
        raise ValueError(f"{points_name} must have shape (..., N, 3), got {tuple(points.shape)}")
    if not points.is_floating_point():
        raise ValueError(f"{points_name} must be a floating tensor (float32/float64), got {points.dtype}")
    if mask is None:
        mask = torch.ones(points.shape[:-1], dtype=torch.bool, device=points.device)
    else:
        if not isinstance(mask, torch.Tensor):
            raise ValueError(f"{mask_name} must be a torch.Tensor of shape (..., N), got {type(mask)}")
        if tuple(mask.shape) != tuple(points.shape[:-1]):
            raise ValueError(
                f"{mask_name} must have shape {tuple(points.shape[:-1])} (the points' shape without "
                f"the last dim), got {tuple(mask.shape)}"
            )
        if mask.is_floating_point() or mask.is_complex():
            raise ValueError(f"{mask_name} must be a bool (or integer 0/1) tensor, got {mask.dtype}")
        if mask.dtype != torch.bool:
            mask = mask != 0
    if points.numel() == 0 or _sum_is_finite(points):  # one cheap pass decides the common case
        return mask
    finite = torch.isfinite(points)
    bad = ~finite.all(dim=-1) & mask
    if bool(bad.any()):
        first = tuple(int(i) for i in bad.nonzero()[0])
        raise ValueError(
            f"{points_name} holds {int(bad.sum())} non-finite valid point(s) (first at index {first}: "
            f"{points[first].tolist()}); valid points must be finite, or mask them out"
        )
    return mask


def _sum_is_finite(points: torch.Tensor) -> bool:
    """Whether the sum of all entries is finite (then every entry is). On the CPU in numpy: one env scan's
    check costs ~3 us there against ~30 us for torch's sum + isfinite + host sync."""
    if numpy_ok(points):
        return bool(np.isfinite(points.numpy().sum()))
    return bool(torch.isfinite(points.sum()))
