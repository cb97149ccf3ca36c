"""Voxel-grid downsampling of fixed-size, masked point clouds (batched, no loop over clouds)."""

from __future__ import annotations

import math

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite

from ._base import CloudTransform, cloud_batch_shape, mask_spec, unbounded_spec
from ._inference import all_true, any_true, numpy_ok
from ._sampling import farthest_point_sample, voxel_hash
from ._checks import (
    check_choice,
    check_cloud,
    check_int_at_least,
    check_keys,
    check_positive,
    check_vector3,
)

__all__ = ["VoxelDownsample", "voxel_downsample", "voxel_downsample_exportable"]

SUBSAMPLE_MODES = ("fps", "random")


def voxel_downsample(
    points: torch.Tensor,
    mask: torch.Tensor | None = None,
    voxel_size: float = 0.1,
    max_points: int = 1024,
    origin: tuple[float, float, float] | None = (0.0, 0.0, 0.0),
    subsample: str = "fps",
    seed: int = 0,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Average the valid points of each voxel; return a fixed number of centroids and a mask.

    Args:
        points: (..., N, 3) float tensor; any leading batch dims.
        mask: (..., N) bool (True = valid point), or ``None`` for all valid.
        voxel_size: edge of the cubic voxels (> 0), in the units of ``points``.
        max_points: M, the fixed number of output points (>= 1).
        origin: a grid corner. A fixed origin keeps the grid still from frame to frame. ``None``
            anchors each cloud's grid at its min bound minus half a voxel, like Open3D's legacy
            ``PointCloud.voxel_down_sample`` (whose centroids it then reproduces).
        subsample: when a cloud has more than M occupied voxels, keep M of them by farthest-point
            sampling (``"fps"``, started from the voxel with the lowest seeded hash) or by the M
            lowest seeded hashes (``"random"``). Both are deterministic for a fixed seed and
            independent of batching.
        seed: seed of the subsample.

    Returns:
        ``(points_ds, mask_ds)`` of shapes (..., M, 3) and (..., M): centroids in ascending voxel-key
        order (x-major), padded with zeros and ``mask_ds == False`` when fewer than M voxels.
    """
    voxel_size = check_positive("voxel_size", voxel_size)
    m = check_int_at_least("max_points", max_points, 1)
    check_choice("subsample", subsample, SUBSAMPLE_MODES)
    origin = check_vector3("origin", origin, allow_none=True)
    seed = check_int_at_least("seed", seed, 0)
    mask = check_cloud(points, mask)

    batch, n = points.shape[:-2], points.shape[-2]
    b = math.prod(batch)
    dev, dt = points.device, points.dtype
    out = torch.zeros(b, m, 3, dtype=dt, device=dev)
    out_mask = torch.zeros(b, m, dtype=torch.bool, device=dev)

    def _shaped():
        return out.reshape(*batch, m, 3), out_mask.reshape(*batch, m)

    if b == 0 or n == 0:
        return _shaped()
    pts = points.reshape(b, n, 3)
    valid = mask.reshape(b, n)
    all_valid = all_true(valid)
    if not all_valid and not any_true(valid):
        return _shaped()
    if b == 1 and subsample == "random" and numpy_ok(points):
        _one_cloud_numpy(pts[0], valid[0], all_valid, voxel_size, m, origin, seed, out[0], out_mask[0])
        return _shaped()
    if b == 1 and not all_valid:  # one cloud (an env step): keep its valid points, then no masking below
        pts = pts[valid].unsqueeze(0)
        n = pts.shape[1]
        valid, all_valid = valid.new_ones(1, n), True

    # Coordinate-major copy (3, b, n): on CPU, reductions and scatters over contiguous rows of one
    # coordinate are several times faster than over (n, 3) rows.
    cols = torch.stack([pts[..., 0], pts[..., 1], pts[..., 2]])
    # Grid coords are floor((p - anchor) / voxel_size), monotone in p, so their bounds come from the
    # points' bounds.
    if all_valid:
        lo_pt, hi_pt = cols.amin(dim=2).T, cols.amax(dim=2).T
    else:
        lo_pt = torch.where(valid, cols, math.inf).amin(dim=2).T
        hi_pt = torch.where(valid, cols, -math.inf).amax(dim=2).T
    if origin is None:  # Open3D: min bound - half a voxel, per cloud
        anchor = torch.where(torch.isfinite(lo_pt), lo_pt, 0.0) - voxel_size * 0.5
        rel = cols - anchor.T.unsqueeze(2)
    else:
        anchor = torch.tensor(origin, dtype=dt, device=dev).expand(b, 3)
        rel = cols - anchor[0].view(3, 1, 1)
    if not all_valid:  # masked-out entries may hold anything: park them in cell 0 (dropped below)
        rel = torch.where(valid, rel, 0.0)
        has = valid.any(dim=1, keepdim=True)
        lo_pt, hi_pt = torch.where(has, lo_pt, anchor), torch.where(has, hi_pt, anchor)
    fcoords = torch.floor(rel.view(3, b * n) / voxel_size)
    fmin = torch.floor((lo_pt - anchor) / voxel_size).amin(dim=0)
    fmax = torch.floor((hi_pt - anchor) / voxel_size).amax(dim=0)
    if not all_valid:
        fmin, fmax = torch.minimum(fmin, torch.zeros_like(fmin)), torch.maximum(fmax, torch.zeros_like(fmax))
    span = max(-float(fmin.min()), float(fmax.max()))
    _check_span(span, voxel_size)

    # One linear key per (cloud, voxel): cloud-major, then x, y, z. Invalid points get the key
    # b * cells, larger than every real key, so they form the last unique key, which is dropped.
    cmin = fmin.long()
    dims = [int(v) + 1 for v in (fmax.long() - cmin).tolist()]
    cells = dims[0] * dims[1] * dims[2]
    _check_keys(b, cells, voxel_size)
    strides = [dims[1] * dims[2], dims[2], 1]
    if (b + 1) * cells < 2**52:  # exact in float64: one matrix-vector product
        sv = torch.tensor(strides, dtype=torch.float64, device=dev)
        offset = -float(fmin.double() @ sv)
        key = torch.addmv(torch.full((b * n,), offset, dtype=torch.float64, device=dev), fcoords.double().T, sv)
        if b > 1:
            key = key.view(b, n) + torch.arange(0, b * cells, cells, dtype=torch.float64, device=dev).unsqueeze(1)
        # int32 keys sort about twice as fast as int64 ones
        key = key.reshape(-1).to(torch.int32 if (b + 1) * cells < 2**31 else torch.long)
    else:
        key = ((fcoords.long() - cmin.unsqueeze(1)) * torch.tensor(strides, device=dev).unsqueeze(1)).sum(dim=0)
        if b > 1:
            key = (key.view(b, n) + torch.arange(0, b * cells, cells, device=dev).unsqueeze(1)).view(-1)
    if not all_valid:
        key = torch.where(valid.reshape(-1), key, b * cells)
    ukey, inv, counts = torch.unique(key, sorted=True, return_inverse=True, return_counts=True)
    ukey = ukey.long()
    counts = counts.to(dt)
    # per-voxel sums, scattered coordinate-major: (3, b*n) into (3, V)
    sums = torch.zeros(3, ukey.numel(), dtype=dt, device=dev)
    sums.scatter_add_(1, inv.expand(3, -1), cols.view(3, b * n))
    if not all_valid:
        ukey, counts, sums = ukey[:-1], counts[:-1], sums[:, :-1]
    cent = (sums / counts).T
    v = ukey.numel()

    if b == 1:
        if v <= m:
            out[0, :v] = cent
            out_mask[0, :v] = True
            return _shaped()
        if subsample == "random":  # the M lowest seeded hashes, in voxel-key order
            idx = torch.sort(_voxel_scores(ukey, dims, cmin, seed), stable=True).indices[:m].sort().values
            out[0] = cent[idx]
            out_mask[0] = True
            return _shaped()
        vb = torch.zeros(v, dtype=torch.long, device=dev)
        nb = torch.tensor([v], device=dev)
        rank = torch.arange(v, device=dev)
    else:
        vb = torch.div(ukey, cells, rounding_mode="floor")  # cloud of each voxel
        nb = torch.bincount(vb, minlength=b)
        rank = torch.arange(v, device=dev) - (torch.cumsum(nb, 0) - nb)[vb]
    over = nb > m
    fit = ~over[vb]
    if bool(fit.any()):
        pos = (vb * m + rank)[fit]
        out.view(b * m, 3).index_copy_(0, pos, cent[fit])
        out_mask.view(b * m).index_fill_(0, pos, True)
    if not bool(over.any()):
        return _shaped()

    # Clouds with more than M voxels: pad their voxels to (K, Vmax) and subsample all at once.
    big = over.nonzero().squeeze(1)
    row = torch.full((b,), -1, dtype=torch.long, device=dev)
    row[big] = torch.arange(big.numel(), device=dev)
    sel = ~fit
    r, q = row[vb[sel]], rank[sel]
    k, vmax = big.numel(), int(nb[big].max())
    padded = torch.zeros(k, vmax, 3, dtype=dt, device=dev)
    padded[r, q] = cent[sel]
    occupied = torch.zeros(k, vmax, dtype=torch.bool, device=dev)
    occupied[r, q] = True
    score = torch.full((k, vmax), 2**40, dtype=torch.long, device=dev)
    score[r, q] = _voxel_scores(ukey[sel], dims, cmin, seed)
    if subsample == "fps":
        idx = farthest_point_sample(padded, occupied, m, score.argmin(dim=1))
    else:
        idx = torch.sort(score, dim=1, stable=True).indices[:, :m]
    idx = idx.sort(dim=1).values  # keep voxel-key order
    out[big] = padded.gather(1, idx.unsqueeze(-1).expand(-1, -1, 3))
    out_mask[big] = True
    return _shaped()


_COORD_BITS = 21  # grid coords in [-2^20, 2^20): 157 km at a 0.15 m voxel, three of them in one int64 key
_COORD_OFFSET = 1 << (_COORD_BITS - 1)
_INVALID_KEY = torch.iinfo(torch.int64).max
_NO_SCORE = 1 << 40  # above every 32-bit voxel hash


def voxel_downsample_exportable(points: torch.Tensor, mask: torch.Tensor, voxel_size: float, max_points: int,
                           origin: tuple[float, float, float], seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`voxel_downsample` (``subsample="random"``, a fixed ``origin``) of ONE cloud, in tensor ops whose
    shapes do not depend on the data, so that ``torch.export`` (and ONNX) can trace it: (N, 3) points and
    (N,) bool mask -> (M, 3) / (M,). The same points bit for bit (tested): the centroids of the occupied
    voxels in voxel-key order (x-major), padded with zeros and ``False``; with more than M voxels, the M
    of lowest seeded hash. The voxels are found by sorting one int64 key per point instead of
    ``torch.unique``, whose output size is the data's; grid coords must lie in [-2^20, 2^20).
    """
    n, m = points.shape[0], int(max_points)
    slots = max(n, m)
    valid_points = torch.where(mask.unsqueeze(-1), points, 0.0)  # invalid entries may hold anything
    ijk = torch.floor((valid_points - torch.tensor(origin, dtype=points.dtype)) / voxel_size).long()
    shifted = ijk + _COORD_OFFSET
    key = (shifted[:, 0] << (2 * _COORD_BITS)) | (shifted[:, 1] << _COORD_BITS) | shifted[:, 2]
    key = torch.where(mask, key, _INVALID_KEY)
    sorted_key, order = torch.sort(key)
    first = torch.cat([torch.ones(1, dtype=torch.bool), sorted_key[1:] != sorted_key[:-1]])
    voxel_of_sorted = torch.cumsum(first.long(), 0) - 1
    voxel = torch.empty_like(voxel_of_sorted).scatter_(0, order, voxel_of_sorted)  # each point's voxel
    weight = mask.to(points.dtype)
    # summed in point order, as the transform's scatter_add and numpy paths do: the same float32 sums
    sums = torch.zeros(slots, 3, dtype=points.dtype).index_add_(0, voxel, valid_points)
    counts = torch.zeros(slots, dtype=points.dtype).index_add_(0, voxel, weight)
    occupied = counts > 0
    centroid = sums / counts.clamp_min(1.0).unsqueeze(-1)
    voxel_ijk = torch.zeros(slots, 3, dtype=torch.long).index_copy_(0, voxel_of_sorted, ijk[order])
    score = torch.where(occupied, voxel_hash(voxel_ijk, seed), _NO_SCORE)
    # the M lowest scores, ties to the lower slot (a stable sort's order) by a unique key: ONNX has no stable sort
    unique_score = score * slots + torch.arange(slots)
    keep = torch.sort(torch.topk(unique_score, m, largest=False).indices).values
    out_mask = occupied[keep]
    return torch.where(out_mask.unsqueeze(-1), centroid[keep], 0.0), out_mask


def _check_span(span: float, voxel_size: float) -> None:
    if span >= 2.0**31:
        raise ValueError(
            f"voxel_size={voxel_size} is too small for clouds spanning {span * voxel_size:.3g} units from "
            f"the grid origin (over 2**31 voxels per axis); use a larger voxel_size"
        )


def _check_keys(b: int, cells: int, voxel_size: float) -> None:
    if (b + 1) * cells >= 2**62:
        raise ValueError(
            f"voxel_size={voxel_size} gives {b} x {cells} voxel keys, more than int64 holds; "
            f"use a larger voxel_size or smaller batches"
        )


def _one_cloud_numpy(pts, valid, all_valid, voxel_size, m, origin, seed, out, out_mask) -> None:
    """The ``subsample="random"`` result for ONE cloud (N, 3) on the CPU, written into ``out`` (M, 3) and
    ``out_mask`` (M,): the batched path's arithmetic step for step (the same float ops in the same
    order, so the same bits), in numpy, whose per-op cost is a fraction of torch's on small arrays.
    Valid points are finite (checked by the caller); the cloud has at least one."""
    p = pts.numpy() if all_valid else pts.numpy()[valid.numpy()]
    dt = p.dtype.type
    lo, hi = p.min(axis=0), p.max(axis=0)
    anchor = lo - voxel_size * 0.5 if origin is None else np.asarray(origin, dtype=dt)
    fcoords = np.floor((p - anchor) / voxel_size)
    fmin, fmax = np.floor((lo - anchor) / voxel_size), np.floor((hi - anchor) / voxel_size)
    span = max(-float(fmin.min()), float(fmax.max()))
    _check_span(span, voxel_size)
    cmin = fmin.astype(np.int64)
    dims = (fmax.astype(np.int64) - cmin + 1).tolist()
    _check_keys(1, dims[0] * dims[1] * dims[2], voxel_size)
    ijk = fcoords.astype(np.int64) - cmin
    key = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    ukey, first, inv, counts = np.unique(key, return_index=True, return_inverse=True, return_counts=True)
    sums = np.zeros((3, ukey.size), dtype=p.dtype)
    np.add.at(sums, (slice(None), inv), p.T)  # sequential, like scatter_add_: the same float32 sums
    cent = (sums / counts.astype(p.dtype)).T
    if ukey.size > m:  # the M lowest seeded hashes (the voxels' grid coords), in voxel-key order
        score = voxel_hash(torch.from_numpy(ijk[first] + cmin), seed).numpy()
        cent = cent[np.sort(np.argsort(score, kind="stable")[:m])]
    v = cent.shape[0]
    out[:v] = torch.from_numpy(np.ascontiguousarray(cent))
    out_mask[:v] = True


def _voxel_scores(keys: torch.Tensor, dims: list[int], cmin: torch.Tensor, seed: int) -> torch.Tensor:
    """The seeded hash of each voxel's grid coords, decoded from its linear key (the cloud offset drops out)."""
    ijk = torch.empty(keys.numel(), 3, dtype=torch.long, device=keys.device)
    rest = keys
    for d in (2, 1, 0):
        ijk[:, d] = rest % dims[d] + cmin[d]
        rest = torch.div(rest, dims[d], rounding_mode="floor")
    return voxel_hash(ijk, seed)


class VoxelDownsample(CloudTransform):
    """Voxel-grid downsampling to a fixed number of points (TorchRL transform).

    In: ``in_keys = [points, mask]``, default ``[("lidar", "points"), ("lidar", "mask")]``, of shapes
    (..., N, 3) float and (..., N) bool. Out: ``out_keys = [points_ds, mask_ds]``, default
    ``[("lidar", "points_ds"), ("lidar", "mask_ds")]``, of shapes (..., M, 3) and (..., M) with
    M = ``max_points``: the centroid of the valid points of each occupied voxel, zero-padded with
    ``mask_ds == False``, subsampled deterministically when more than M voxels are occupied.
    See :func:`voxel_downsample` for the arguments. Runs on step, reset and ``forward``; the new
    keys get an ``Unbounded`` (points) and a bool ``Binary`` (mask) spec with the parent's batch dims.
    """

    def __init__(
        self,
        voxel_size: float,
        max_points: int,
        in_keys=None,
        out_keys=None,
        origin: tuple[float, float, float] | None = (0.0, 0.0, 0.0),
        subsample: str = "fps",
        seed: int = 0,
    ):
        self.voxel_size = check_positive("voxel_size", voxel_size)
        self.max_points = check_int_at_least("max_points", max_points, 1)
        self.subsample = check_choice("subsample", subsample, SUBSAMPLE_MODES)
        self.origin = check_vector3("origin", origin, allow_none=True)
        self.seed = check_int_at_least("seed", seed, 0)
        if in_keys is None:
            in_keys = [("lidar", "points"), ("lidar", "mask")]
        if out_keys is None:
            out_keys = [("lidar", "points_ds"), ("lidar", "mask_ds")]
        in_keys = check_keys("in_keys", in_keys, 2)
        out_keys = check_keys("out_keys", out_keys, 2)
        super().__init__(in_keys=in_keys, out_keys=out_keys)

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        points = self._get(tensordict, self.in_keys[0])
        if points is None:
            return tensordict
        mask = self._get(tensordict, self.in_keys[1])
        pts, msk = voxel_downsample(
            points, mask, self.voxel_size, self.max_points, self.origin, self.subsample, self.seed
        )
        tensordict.set(self.out_keys[0], pts)
        tensordict.set(self.out_keys[1], msk)
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = self._in_spec(observation_spec, self.in_keys[0])
        batch = cloud_batch_shape(spec, self.in_keys[0], type(self).__name__)
        m = self.max_points
        observation_spec[self.out_keys[0]] = unbounded_spec((*batch, m, 3), spec.dtype, spec.device)
        observation_spec[self.out_keys[1]] = mask_spec((*batch, m), spec.device)
        return observation_spec

    def extra_repr(self) -> str:
        return (
            f"voxel_size={self.voxel_size}, max_points={self.max_points}, origin={self.origin}, "
            f"subsample={self.subsample!r}, seed={self.seed}"
        )
