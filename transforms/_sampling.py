"""Deterministic sampling helpers: integer hashing of grid cells and batched farthest-point sampling."""

from __future__ import annotations

import math

import numpy as np
import torch

_U32 = 0xFFFFFFFF


def _hash32(x: torch.Tensor) -> torch.Tensor:
    """A 32-bit integer mix (int64 tensors or arrays in, values in [0, 2**32) out; no int64 overflow)."""
    x = x & _U32
    x = (((x >> 16) ^ x) * 0x45D9F3B) & _U32
    x = (((x >> 16) ^ x) * 0x45D9F3B) & _U32
    return (x >> 16) ^ x


def voxel_hash(ijk: torch.Tensor, seed: int) -> torch.Tensor:
    """Pseudo-random score of each voxel from its integer grid coords (V, 3) and the seed.

    It depends only on the voxel and the seed, so a cloud gets the same subsample alone or in a
    batch, and (with a fixed grid origin) a voxel that stays occupied from frame to frame keeps its
    score, which keeps the subsample stable.
    """
    if ijk.device.type == "cpu" and not torch.compiler.is_compiling():  # numpy: a third of torch's per-op cost
        a = ijk.numpy()
        h = _hash32(np.full(a.shape[0], seed & _U32, dtype=np.int64) + 0x9E3779B9)
        for d in range(3):
            h = _hash32(h ^ (a[:, d] & _U32))
        return torch.from_numpy(h)
    h = _hash32(torch.full_like(ijk[:, 0], seed & _U32) + 0x9E3779B9)
    for d in range(3):
        h = _hash32(h ^ (ijk[:, d] & _U32))
    return h


def farthest_point_sample(
    pts: torch.Tensor, valid: torch.Tensor, m: int, start: torch.Tensor, backend: str = "auto"
) -> torch.Tensor:
    """Indices (K, m) of ``m`` farthest points of each of K padded clouds (K, V, 3).

    ``valid`` (K, V) marks real entries (padding is never picked, so each cloud needs at least
    ``m`` of them); ``start`` (K,) is the first pick of each cloud. The loop runs over the ``m``
    picks, each pick batched over all clouds. ``backend="auto"`` runs the loop in numpy for CPU
    tensors (the same arithmetic at about a third of torch's per-op overhead) and in torch
    otherwise; ``"numpy"`` / ``"torch"`` force one.
    """
    if backend == "auto":
        backend = "numpy" if pts.device.type == "cpu" else "torch"
    if backend == "numpy":
        return _fps_numpy(pts, valid, m, start)
    return _fps_torch(pts, valid, m, start)


def _fps_numpy(pts: torch.Tensor, valid: torch.Tensor, m: int, start: torch.Tensor) -> torch.Tensor:
    k, v, _ = pts.shape
    p = pts.detach().cpu().numpy()
    x, y, z = (np.ascontiguousarray(p[..., i]) for i in range(3))
    dist = np.full((k, v), np.inf, dtype=p.dtype)
    dist[~valid.cpu().numpy()] = -1.0
    rows = np.arange(k)
    cur = start.cpu().numpy().copy()
    idx = np.empty((m, k), dtype=np.int64)
    d = np.empty((k, v), dtype=p.dtype)
    t = np.empty((k, v), dtype=p.dtype)
    for i in range(m):
        idx[i] = cur
        np.subtract(x, x[rows, cur][:, None], out=d)
        np.multiply(d, d, out=d)
        for c in (y, z):
            np.subtract(c, c[rows, cur][:, None], out=t)
            np.multiply(t, t, out=t)
            d += t
        np.minimum(dist, d, out=dist)
        cur = dist.argmax(axis=1)
    return torch.from_numpy(np.ascontiguousarray(idx.T)).to(pts.device)


def _fps_torch(pts: torch.Tensor, valid: torch.Tensor, m: int, start: torch.Tensor) -> torch.Tensor:
    k, v, _ = pts.shape
    x, y, z = (pts[..., i].contiguous() for i in range(3))
    dist = torch.full((k, v), math.inf, dtype=pts.dtype, device=pts.device)
    dist.masked_fill_(~valid, -1.0)
    picks = []
    cur = start.unsqueeze(1)
    for _ in range(m):
        picks.append(cur)
        d = (x - x.gather(1, cur)).square_()
        for c in (y, z):
            d += (c - c.gather(1, cur)).square_()
        torch.minimum(dist, d, out=dist)
        cur = dist.argmax(dim=1, keepdim=True)
    return torch.cat(picks, dim=1)
