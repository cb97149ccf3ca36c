"""Fixed-shape torch versions of the chain's steps, for ``torch.export``.

The transforms' per-step paths branch on the data (the number of occupied voxels, of valid or kept points)
and drop to numpy or C for speed; an exported program needs one graph of tensor ops whose shapes do not
depend on the data. Each function here computes what its transform computes, with masks where the
transform gathers (tested equal to float rounding on recorded scans).
"""

from __future__ import annotations

import torch

from transforms._sampling import voxel_hash
from transforms.pointnet import PointNetEncoder, masked_max_pool
from transforms.segnet import PointSegNet

_COORD_BITS = 21  # grid coords in [-2^20, 2^20): 157 km at a 0.15 m voxel, three of them in one int64 key
_COORD_OFFSET = 1 << (_COORD_BITS - 1)
_INVALID_KEY = torch.iinfo(torch.int64).max
_NO_SCORE = 1 << 40  # above every 32-bit voxel hash


def voxel_downsample_fixed(points: torch.Tensor, mask: torch.Tensor, voxel_size: float, max_points: int,
                           origin: tuple[float, float, float], seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``transforms.voxel_downsample(..., subsample="random")`` of ONE cloud, (N, 3) / (N,) -> (M, 3) / (M,).

    The centroids of the occupied voxels in voxel-key order (x-major), padded with zeros and ``False``;
    with more than M voxels, the M of lowest seeded hash, as the transform keeps them. The voxels are
    found by sorting one int64 key per point instead of ``torch.unique``, whose output size is the data's.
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


def segment_fixed(model: PointSegNet, points: torch.Tensor, mask: torch.Tensor, keep_lookup: torch.Tensor,
                  with_features: bool, compact: bool = True):
    """``segment_points`` of a (1, M) cloud: ``(labels, keep[, features])``, as the transform computes them.

    ``compact``: as in ``PointSegNet.predict_cloud``, the full head runs only on the points the screen passes
    and the encoder's last layers only on the kept points; their numbers are the data's, which
    ``torch.export`` takes as unbacked sizes (``nonzero``): the per-step path's work (~3x less than dense
    here). ``compact=False`` runs both on every point with masks, for AOTInductor, whose matmul lowering
    cannot take an unbacked size (torch 2.13).
    """
    if not compact:
        labels, deep = model.predict(points, mask)
        keep = keep_lookup[labels] & mask
        last = model.encoder.mlp(deep, model.global_layer + 1)[-1] if with_features else None
        return (labels, keep, masked_max_pool(last, keep)) if with_features else (labels, keep)
    enc = model.encoder
    x = torch.where(mask.unsqueeze(-1), points, 0.0)
    outs = enc.mlp(x, 0, model.global_layer + 1)
    local, deep = outs[enc.local_layer], outs[-1]
    glob = masked_max_pool(deep, mask)
    passed = mask & (model._screen(local, glob) > model.screen_threshold) if model.screen_width else mask
    idx = passed[0].nonzero().squeeze(1)
    # one spare query (point 0, its result dropped): AOTInductor's matmul lowering cannot take an unbacked size
    # that may be 0, one that is >= 1 it can
    queries = torch.cat([idx, idx.new_zeros(1)])
    logits = model._head(local[:, queries], glob, x, mask, queries=x[:, queries])[0, :-1]
    labels = torch.zeros_like(mask, dtype=torch.long).index_put((torch.zeros_like(idx), idx), logits.argmax(-1))
    keep = keep_lookup[labels] & mask
    if not with_features:
        return labels, keep
    kept = deep[:, keep[0].nonzero().squeeze(1)]
    last = enc.mlp(kept, model.global_layer + 1)[-1] if model.global_layer + 1 < len(enc.widths) else kept
    # the max over the kept points; with none kept, zeros (the features are >= 0, out of a ReLU)
    return labels, keep, torch.cat([last.new_zeros(1, 1, last.shape[-1]), last], dim=1).amax(dim=1)


def encode_fixed(encoder: PointNetEncoder, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``PointNetFeatures``' global feature of a (1, M) cloud, over all points with the mask."""
    _, last = encoder.point_features(points, mask)
    return masked_max_pool(last, mask)
