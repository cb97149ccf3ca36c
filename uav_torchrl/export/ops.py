"""Fixed-shape torch versions of the chain's steps, for ``torch.export``.

The transforms' per-step paths branch on the data (the number of occupied voxels, of valid or kept points)
and drop to numpy or C for speed; an exported program needs one graph of tensor ops whose shapes do not
depend on the data. Each function here computes what its transform computes, with masks where the
transform gathers (tested equal to float rounding on recorded scans); the voxel grid's is
``transforms.voxel_downsample_exportable``.
"""

from __future__ import annotations

import torch

from transforms import PointNetEncoder, PointSegNet, masked_max_pool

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
