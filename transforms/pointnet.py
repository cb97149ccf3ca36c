"""PointNet for masked, fixed-size clouds: the encoder (shared MLP + masked max pool) and its weight files.

``PointNetEncoder`` is "the pre-trained PointNet" of the project: it is trained inside
``transforms.segnet.PointSegNet`` (see ``uav_torchrl.models.segmentation_training``) and saved on its own, so that a
policy can load it with :func:`load_pointnet_encoder`. Weight files are ``torch.save``'d dicts
``{"kind", "config", "state_dict", "meta"}`` that load with ``weights_only=True``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import torch
from torch import nn
from torch.nn import functional as F

from ._checks import check_cloud, check_int_at_least
from .weights_file import load_weights

__all__ = ["PointNetEncoder", "load_pointnet_encoder", "masked_max_pool", "WEIGHTS_DIR"]

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
ENCODER_FILE = "pointnet_encoder.pt"


def masked_max_pool(features: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Max of non-negative (B, N, F) ``features`` over the points where ``mask`` (B, N) is True.

    The features come out of a ReLU (>= 0), so zeroing the invalid ones and taking the plain max
    is exact, ignores whatever the invalid points hold (NaN included) and gives zeros, not -inf,
    for a cloud without a valid point.
    """
    return torch.where(mask.unsqueeze(-1), features, 0.0).amax(dim=-2)


def _widths(widths) -> tuple[int, ...]:
    try:
        out = tuple(check_int_at_least("widths[i]", w, 1) for w in widths)
    except TypeError:
        raise ValueError(f"widths must be a sequence of positive integers, got {widths!r}") from None
    if not out:
        raise ValueError("widths must hold at least one layer width")
    return out


class _SharedMLP(nn.Module):
    """Per-point Linear -> (LayerNorm) -> ReLU layers; returns every layer's output."""

    def __init__(self, in_dim: int, widths: tuple[int, ...], layernorm: bool):
        super().__init__()
        dims = (in_dim, *widths)
        self.linears = nn.ModuleList(nn.Linear(a, b) for a, b in zip(dims[:-1], dims[1:]))
        self.norms = nn.ModuleList(nn.LayerNorm(w) if layernorm else nn.Identity() for w in widths)

    def forward(self, x: torch.Tensor, start: int = 0, stop: int | None = None) -> list[torch.Tensor]:
        """Outputs of layers ``start .. stop - 1`` (all by default); ``x`` is layer ``start``'s input."""
        outs = []
        for lin, norm in list(zip(self.linears, self.norms))[start:stop]:
            x = F.relu(norm(lin(x)))
            outs.append(x)
        return outs


class _TNet(nn.Module):
    """PointNet's input T-Net: a small PointNet regressing a (in_dim x in_dim) transform, identity at init."""

    def __init__(self, in_dim: int, layernorm: bool):
        super().__init__()
        self.in_dim = in_dim
        self.mlp = _SharedMLP(in_dim, (64, 128), layernorm)
        self.head = nn.Sequential(nn.Linear(128, 64), nn.ReLU(), nn.Linear(64, in_dim * in_dim))
        nn.init.zeros_(self.head[-1].weight)
        nn.init.zeros_(self.head[-1].bias)

    def forward(self, x: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        g = masked_max_pool(self.mlp(x)[-1], mask)
        t = self.head(g).view(-1, self.in_dim, self.in_dim) + torch.eye(self.in_dim, dtype=x.dtype, device=x.device)
        return torch.bmm(x, t)


class PointNetEncoder(nn.Module):
    """PointNet encoder: shared per-point MLP (Linear -> LayerNorm -> ReLU), max pool over valid points.

    In: ``points`` (..., N, in_dim) float and ``mask`` (..., N) bool (or ``None``: all valid); any
    leading batch dims. Invalid points may hold anything (they never reach the output).
    Out: ``(global, per_point)``: ``global`` (..., F) with F = ``widths[-1]``, the max of the last
    layer over the valid points (zeros for a cloud without a valid point), and ``per_point``
    (..., N, F_local) with F_local = ``widths[local_layer]``, the per-point features of that layer
    (zeros at invalid points). ``tnet=True`` adds PointNet's input T-Net (off by default, as in
    ManiSkill's RL PointNet). Permutation invariant in the points.
    """

    def __init__(self, in_dim: int = 3, widths=(64, 128, 256), layernorm: bool = True, tnet: bool = False,
                 local_layer: int = 0):
        super().__init__()
        self.in_dim = check_int_at_least("in_dim", in_dim, 1)
        self.widths = _widths(widths)
        if not -len(self.widths) <= int(local_layer) < len(self.widths):
            raise ValueError(f"local_layer must index widths={self.widths}, got {local_layer}")
        self.local_layer = int(local_layer) % len(self.widths)
        self.layernorm, self.use_tnet = bool(layernorm), bool(tnet)
        self.tnet = _TNet(self.in_dim, self.layernorm) if self.use_tnet else None
        self.mlp = _SharedMLP(self.in_dim, self.widths, self.layernorm)

    @property
    def out_dim(self) -> int:
        return self.widths[-1]

    @property
    def local_dim(self) -> int:
        return self.widths[self.local_layer]

    def config(self) -> dict:
        return {"in_dim": self.in_dim, "widths": list(self.widths), "layernorm": self.layernorm,
                "tnet": self.use_tnet, "local_layer": self.local_layer}

    def point_features(self, points: torch.Tensor, mask: torch.Tensor, upto: int = -1) -> tuple[torch.Tensor, torch.Tensor]:
        """(local, deep) per-point features of flat (B, N, in_dim) points, bool mask (B, N); unchecked.

        ``deep`` is layer ``upto``'s output (default the last); the layers after it are not run
        (:meth:`compact_global` with ``start`` runs them, e.g. on a few points only). ``upto`` must be >= ``local_layer``.
        """
        x = torch.where(mask.unsqueeze(-1), points, 0.0)  # invalid points may hold NaN/inf
        if self.tnet is not None:
            x = self.tnet(x, mask)
        outs = self.mlp(x, 0, upto % len(self.widths) + 1)
        return outs[self.local_layer], outs[-1]

    def _flat(self, points: torch.Tensor, mask: torch.Tensor | None):
        """Checked ``(points (B, N, in_dim), mask (B, N), batch dims)`` of any-batch inputs."""
        if points.ndim < 2 or points.shape[-1] != self.in_dim:
            raise ValueError(f"points must have shape (..., N, {self.in_dim}), got {tuple(points.shape)}")
        mask = _check_mask(points, mask)
        batch, n = points.shape[:-2], points.shape[-2]
        b = math.prod(batch)
        return points.reshape(b, n, self.in_dim), mask.reshape(b, n), batch

    def forward(self, points: torch.Tensor, mask: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        pts, msk, batch = self._flat(points, mask)
        n = pts.shape[1]
        local, last = self.point_features(pts, msk)
        glob = masked_max_pool(last, msk)
        local = torch.where(msk.unsqueeze(-1), local, 0.0)
        return glob.reshape(*batch, self.out_dim), local.reshape(*batch, n, self.local_dim)

    def global_features(self, points: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """``forward(points, mask)[0]``, the (..., F) global feature, computed on the valid points only.

        Without a T-Net each point's features depend on that point alone, so the encoder runs on the
        valid points gathered from all clouds and their max is taken per cloud: when a mask keeps a
        fraction of the points (a segmentation keep-mask), the cost drops by that fraction.
        """
        if self.tnet is not None:  # the T-Net mixes the points of a cloud: the full pass
            return self.forward(points, mask)[0]
        pts, msk, batch = self._flat(points, mask)
        return self.compact_global(pts, msk).reshape(*batch, self.out_dim)

    def compact_global(self, points: torch.Tensor, mask: torch.Tensor, start: int = 0) -> torch.Tensor:
        """:meth:`global_features` of flat (B, N, C) inputs and a bool (B, N) mask, unchecked and
        differentiable (a policy trains the encoder through it); no T-Net. ``start`` > 0: the inputs are
        layer ``start - 1``'s per-point outputs, and only the layers from ``start`` on run (on the masked
        points alone). Not vmappable (the number of valid points is data-dependent)."""
        b, n = mask.shape
        flat_mask = mask.reshape(b * n)
        x = points.reshape(b * n, points.shape[-1])[flat_mask]
        outs = self.mlp(x, start)
        last = outs[-1] if outs else x  # (K, F), >= 0 (ReLU)
        if b == 1:
            return last.amax(dim=0, keepdim=True) if last.shape[0] else last.new_zeros(1, self.out_dim)
        cloud = torch.arange(b, device=points.device).repeat_interleave(n)[flat_mask]
        index = cloud.unsqueeze(1).expand(-1, self.out_dim)
        return last.new_zeros(b, self.out_dim).scatter_reduce(0, index, last, "amax")


def _check_mask(points: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    if points.shape[-1] == 3:
        return check_cloud(points, mask)
    if not points.is_floating_point():
        raise ValueError(f"points must be a floating tensor, got {points.dtype}")
    if mask is None:
        return torch.ones(points.shape[:-1], dtype=torch.bool, device=points.device)
    if tuple(mask.shape) != tuple(points.shape[:-1]):
        raise ValueError(f"mask must have shape {tuple(points.shape[:-1])}, got {tuple(mask.shape)}")
    return mask if mask.dtype == torch.bool else mask != 0


def load_pointnet_encoder(path: str | os.PathLike | None = None) -> PointNetEncoder:
    """The pre-trained encoder (eval mode) from ``path``, by default ``transforms/weights/pointnet_encoder.pt``."""
    blob = load_weights(WEIGHTS_DIR / ENCODER_FILE if path is None else path, "pointnet_encoder")
    enc = PointNetEncoder(**blob["config"])
    enc.load_state_dict(blob["state_dict"])
    return enc.eval()
