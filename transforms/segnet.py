"""The segmentation network: PointNet per-point features ++ global feature (+ local shape moments) -> classes.

``PointSegNet`` labels each point of a cloud background / gate / drone; ``PointSegmentation``
(``transforms.segmentation``) wraps it as a TorchRL transform. Its encoder is a ``PointNetEncoder``, the
policy's pretrained PointNet.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from . import _native
from ._checks import check_int_at_least
from ._inference import DerivedWeights, dense_numpy, layer_arrays, layer_norm_numpy, matmul, numpy_ok
from .pointnet import PointNetEncoder, _SharedMLP, _widths, masked_max_pool

__all__ = ["PointSegNet", "local_moments"]


MOMENT_BASE, MOMENT_PER_M = 0.15, 0.04  # local_moments' sigma: max(base, per_m * range), times the scale


def local_moments(points: torch.Tensor, mask: torch.Tensor, scales, base: float = MOMENT_BASE,
                  per_m: float = MOMENT_PER_M, queries: torch.Tensor | None = None) -> torch.Tensor:
    """Local shape features (B, N, 10 * len(scales)) of each point from its weighted neighbourhood.

    ``queries`` (B, K, 3), by default ``points``: the positions whose features are computed (B, K, ...),
    each over the neighbourhood of all valid ``points``; features of a query do not depend on the
    other queries, so a few queries cost K / N of the full pass.

    For each scale s, neighbour j of point i weighs ``max(0, 1 - |p_j - p_i|^2 / sigma_i^2)`` with
    ``sigma_i = s * max(base, per_m * |p_i|)`` (neighbourhoods grow with range like the ray spacing);
    only valid neighbours count. Features: log of the weight sum, the weighted mean offset / sigma_i (3)
    and the weighted covariance / sigma_i^2 (6: xx yy zz xy xz yz). A compact kernel, not exp, whose underflow
    is slow on CPU. On the CPU with the compiled kernels (``transforms._native``) one C loop over the pairs,
    summed in double about the query (exact where the matmul form loses digits at long range); otherwise
    matmuls (no kNN sort) in torch, or numpy for one cloud.
    ``points`` must be zero at invalid entries; ``mask`` may be ``None`` when all are valid.
    """
    qp = points if queries is None else queries
    if numpy_ok(points) and numpy_ok(qp) and (points.shape[0] == 1 or _native.library_for(points) is not None):
        valid = None if mask is None else mask.numpy()
        return torch.from_numpy(_moments_of_arrays(points.numpy(), valid, qp.numpy(), scales, base, per_m))
    sc = torch.tensor([float(v) for v in scales], dtype=points.dtype, device=points.device).view(-1, 1, 1, 1)
    sq = (points * points).sum(-1)
    sq_q = sq if queries is None else (qp * qp).sum(-1)
    # squared distances laid out (B, N neighbours, K queries), so that the moments are q^T @ w with both
    # operands contiguous: ~2.5x faster on CPU than w @ q, whose 10-column output takes a slow GEMM path
    d2 = torch.baddbmm(sq.unsqueeze(-1) + sq_q.unsqueeze(-2), points, qp.transpose(1, 2), alpha=-2.0).clamp_min_(0)
    lift = torch.cat([torch.ones_like(points[..., :1]), points, points * points,
                      points[..., _PAIR_A] * points[..., _PAIR_B]], dim=-1)  # 1 x y z xx yy zz xy xz yz
    if mask is not None:  # None: every point valid
        lift = lift * mask.unsqueeze(-1).to(points.dtype)  # invalid rows 0
    lift = lift.transpose(1, 2)  # (B, 10, N)
    ss = sc * (qp.norm(dim=-1) * per_m).clamp_min(base).unsqueeze(-2)  # sigma (S, B, 1, K)
    w = (d2 * (-1.0 / (ss * ss))).add_(1.0).clamp_min_(0.0)  # (S, B, N, K)
    mom = torch.matmul(lift, w).transpose(-1, -2)  # (S, B, K, 10)
    c = mom[..., :1].clamp_min(1e-6)
    mean, sec = mom[..., 1:4] / c, mom[..., 4:] / c
    outer = torch.cat([mean * mean, mean[..., _PAIR_A] * mean[..., _PAIR_B]], dim=-1)
    sig = ss.transpose(-1, -2)  # (S, B, K, 1)
    feats = torch.cat([c.log(), (mean - qp) / sig, (sec - outer) / (sig * sig)], dim=-1)  # (S, B, K, 10)
    return feats.permute(1, 2, 0, 3).reshape(qp.shape[0], qp.shape[1], 10 * sc.shape[0])


_PAIR_A, _PAIR_B = [0, 0, 1], [1, 2, 2]  # the xy, xz, yz products
_LIFT_I = np.array([0, 0, 0, 0, 1, 2, 3, 1, 1, 2])  # rows of (1, x, y, z) whose products are
_LIFT_J = np.array([0, 1, 2, 3, 1, 2, 3, 2, 3, 3])  # 1 x y z xx yy zz xy xz yz
_OUTER_I, _OUTER_J = np.array([0, 1, 2, 0, 0, 1]), np.array([0, 1, 2, 1, 2, 2])  # xx yy zz xy xz yz


def _moments_of_arrays(p: np.ndarray, valid: np.ndarray | None, q: np.ndarray, scales, base: float,
                       per_m: float) -> np.ndarray:
    """:func:`local_moments` of numpy arrays p (B, N, 3), valid (B, N) or None, q (B, K, 3) -> (B, K, 10 * S):
    the compiled loop over the pairs within reach where it loads (no (B, N, K) temporaries), otherwise the
    numpy form cloud by cloud."""
    lib = _native.library_for(p)
    if lib is not None:
        return _native.local_moments(lib, p, valid, q, scales, base, per_m)
    return np.stack([_local_moments_numpy(p[b], q[b], None if valid is None else valid[b], scales, base, per_m)
                     for b in range(p.shape[0])])


def _local_moments_numpy(p: np.ndarray, q: np.ndarray, valid: np.ndarray | None, scales, base: float,
                         per_m: float) -> np.ndarray:
    """:func:`local_moments` of ONE cloud in numpy: p (N, 3) (zeros at invalid entries), q (K, 3), valid
    (N,) bool or None -> (K, 10 * S). The same formulas (float rounding aside) in less than half the time:
    numpy's per-op cost on these small arrays is a fraction of torch's (the matmuls go through torch)."""
    s, k = len(scales), q.shape[0]
    sq, sq_q = (p * p).sum(1), (q * q).sum(1)
    d2 = np.maximum(sq[:, None] + sq_q[None, :] - 2.0 * matmul(p, q.T), 0.0)  # (N, K)
    sig = (np.asarray(scales, dtype=p.dtype)[:, None] * np.maximum(np.sqrt(sq_q) * per_m, base)).reshape(-1)
    w = np.tile(d2, (1, s))  # (N, S * K), scale-major columns
    w *= -1.0 / (sig * sig)
    w += 1.0
    np.maximum(w, 0.0, out=w)
    ext = np.empty((4, p.shape[0]), dtype=p.dtype)  # rows 1, x, y, z (the 1 is 0 at invalid points)
    ext[0] = 1.0 if valid is None else valid
    ext[1:] = p.T
    mom = matmul(ext[_LIFT_I] * ext[_LIFT_J], w)  # (10, S * K)
    c = np.maximum(mom[0], 1e-6)
    rest = mom[1:] / c
    mean, sec = rest[:3], rest[3:]
    outer = mean[_OUTER_I] * mean[_OUTER_J]
    feats = np.concatenate([np.log(c)[None], (mean - np.tile(q.T, (1, s))) / sig, (sec - outer) / (sig * sig)])
    return np.ascontiguousarray(feats.reshape(10, s, k).transpose(2, 1, 0).reshape(k, s * 10))


class PointSegNet(nn.Module):
    """PointNet segmentation net: per-point local features ++ global feature -> per-point MLP -> classes.

    In: ``points`` (B, N, 3) float, ``mask`` (B, N) bool (flat batch; see ``segment_points`` for any
    batch dims and checks). ``forward`` -> ``(logits, global, deep)``: ``logits`` (B, N, num_classes) of
    the full head at every point, the global feature (B, F) (the max pool of encoder layer
    ``global_layer``, by default the last) and that layer's per-point features (B, N, F). The first head
    layer is split into a per-point part and a per-cloud part (``W [l; g] = W_l l + W_g g``), so the
    global feature is projected once per cloud. ``moments`` (scales, e.g. ``(1.0, 3.0)``) adds local
    shape features per point (:func:`local_moments` through a small MLP), which plain PointNet lacks;
    the encoder itself stays a plain PointNet.

    Speed options, for the per-step case (see :meth:`predict`): ``global_layer`` < the last runs the
    encoder only up to that layer (the last layer is then run on the kept points alone, for the
    policy's features: :meth:`kept_features`), and ``screen_width`` > 0 adds a cheap moment-free
    "screen" head that calls a point background when its logit of "gate or drone" is at most
    ``screen_threshold``; the full head (and its N x N local moments) then runs on the other points
    only. ``predict`` gives the same labels whichever points the head runs on.
    """

    def __init__(self, encoder: PointNetEncoder | None = None, head_widths=(128, 64), num_classes: int = 3,
                 moments=(), moment_width: int = 64, global_layer: int = -1, screen_width: int = 0,
                 screen_threshold: float = 0.0):
        super().__init__()
        self.encoder = encoder if encoder is not None else PointNetEncoder()
        self.head_widths = _widths(head_widths)
        self.num_classes = check_int_at_least("num_classes", num_classes, 2)
        self.moments = tuple(float(v) for v in moments)
        if any(not v > 0 for v in self.moments):
            raise ValueError(f"moments must be positive scales, got {moments!r}")
        self.moment_width = check_int_at_least("moment_width", moment_width, 1)
        layers = len(self.encoder.widths)
        if not -layers <= int(global_layer) < layers or int(global_layer) % layers < self.encoder.local_layer:
            raise ValueError(f"global_layer must index the encoder's widths {self.encoder.widths} at or after "
                             f"its local_layer {self.encoder.local_layer}, got {global_layer}")
        self.global_layer = int(global_layer) % layers
        self.screen_width = check_int_at_least("screen_width", screen_width, 0)
        self.screen_threshold = float(screen_threshold)
        if not math.isfinite(self.screen_threshold):
            raise ValueError(f"screen_threshold must be a finite logit, got {screen_threshold!r}")
        ln = self.encoder.layernorm
        h0, g = self.head_widths[0], self.encoder.widths[self.global_layer]
        self.local_proj = nn.Linear(self.encoder.local_dim, h0)
        self.global_proj = nn.Linear(g, h0, bias=False)
        self.moment_mlp = _SharedMLP(10 * len(self.moments), (self.moment_width,), ln) if self.moments else None
        self.moment_proj = nn.Linear(self.moment_width, h0, bias=False) if self.moments else None
        self.norm0 = nn.LayerNorm(h0) if ln else nn.Identity()
        self.rest = _SharedMLP(h0, self.head_widths[1:], ln) if len(self.head_widths) > 1 else None
        self.out = nn.Linear(self.head_widths[-1], self.num_classes)
        self._derived = DerivedWeights()  # numpy views of the head's weights for one-cloud inference
        if self.screen_width:
            w = self.screen_width
            self.screen_local = nn.Linear(self.encoder.local_dim, w)
            self.screen_global = nn.Linear(g, w, bias=False)
            self.screen_norm = nn.LayerNorm(w) if ln else nn.Identity()
            self.screen_out = nn.Linear(w, 1)

    def config(self) -> dict:
        return {"encoder": self.encoder.config(), "head_widths": list(self.head_widths),
                "num_classes": self.num_classes, "moments": list(self.moments), "moment_width": self.moment_width,
                "global_layer": self.global_layer, "screen_width": self.screen_width,
                "screen_threshold": self.screen_threshold}

    def _encode(self, points: torch.Tensor, mask: torch.Tensor):
        local, deep = self.encoder.point_features(points, mask, self.global_layer)
        return local, deep, masked_max_pool(deep, mask)

    def _head(self, local, glob, points, mask, queries=None) -> torch.Tensor:
        """Logits at the rows of ``local`` (B, K, .); ``queries`` (B, K, 3) their points (default all)."""
        moments = self._moments(points, mask, queries) if self.moments else None
        return self._head_rows(local, self.global_proj(glob).unsqueeze(-2), moments)

    def _moments(self, points, mask, queries=None) -> torch.Tensor:
        """The local moments (B, K, M) at ``queries`` (B, K, 3) among each cloud's valid ``points``."""
        x = points if mask is None else torch.where(mask.unsqueeze(-1), points, 0.0)
        return local_moments(x, mask, self.moments, queries=queries)

    def _head_rows(self, local, glob_proj, moments) -> torch.Tensor:
        """The head's logits from its per-row inputs: ``local`` features, the projected global feature
        (broadcast to them) and the local ``moments`` (``None`` without moments); any leading shape."""
        h = self.local_proj(local) + glob_proj
        if moments is not None:
            h = h + self.moment_proj(self.moment_mlp(moments)[-1])
        h = F.relu(self.norm0(h))
        if self.rest is not None:
            h = self.rest(h)[-1]
        return self.out(h)

    def _screen(self, local, glob) -> torch.Tensor:
        h = self.screen_local(local) + self.screen_global(glob).unsqueeze(-2)
        return self.screen_out(F.relu(self.screen_norm(h))).squeeze(-1)

    def outputs(self, points: torch.Tensor, mask: torch.Tensor) -> dict:
        """Every output at every point (for training): ``logits``, ``screen`` (B, N) or None, ``global``, ``deep``."""
        local, deep, glob = self._encode(points, mask)
        screen = self._screen(local, glob) if self.screen_width else None
        return {"logits": self._head(local, glob, points, mask), "screen": screen, "global": glob, "deep": deep}

    def forward(self, points: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Returns ``(logits (B,N,C), global (B,F), deep per-point features (B,N,F))``."""
        local, deep, glob = self._encode(points, mask)
        return self._head(local, glob, points, mask), glob, deep

    def predict(self, points: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(labels (B, N) int64, deep (B, N, F))``: the argmax class, 0 (background) at invalid and
        screened-out points; the full head runs densely (one cloud of valid points: :meth:`predict_cloud`)."""
        local, deep, glob = self._encode(points, mask)
        labelled = mask & (self._screen(local, glob) > self.screen_threshold) if self.screen_width else mask
        return torch.where(labelled, self._head(local, glob, points, mask).argmax(-1), 0), deep

    def predict_cloud(self, points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """:meth:`predict` of ONE cloud of valid points only, (1, N, 3): ``(labels (1, N), deep (1, N, F))``.

        The per-step path: no masking work, and with a screen the full head runs on the passed points only.
        """
        enc = self.encoder
        if enc.tnet is not None:
            return self.predict(points, torch.ones(points.shape[:2], dtype=torch.bool, device=points.device))
        outs = enc.mlp(points, 0, self.global_layer + 1)
        local, deep = outs[enc.local_layer], outs[-1]
        glob = deep.amax(dim=1)
        if not self.screen_width:
            return self._head(local, glob, points, None).argmax(-1), deep
        if numpy_ok(local):  # the head on a few points: numpy's per-op cost is a fraction of torch's
            idx = np.flatnonzero(self._screen(local, glob)[0].numpy() > self.screen_threshold)
            labels = np.zeros(points.shape[1], dtype=np.int64)
            if idx.size:
                p = points[0].numpy()
                labels[idx] = self._head_numpy(local[0].numpy()[idx], glob[0].numpy(), p, p[idx]).argmax(-1)
            return torch.from_numpy(labels)[None], deep
        labels = torch.zeros(points.shape[:2], dtype=torch.long, device=points.device)
        idx = (self._screen(local, glob)[0] > self.screen_threshold).nonzero().squeeze(1)
        if idx.numel():
            labels[:, idx] = self._head(local[:, idx], glob, points, None, queries=points[:, idx]).argmax(-1)
        return labels, deep

    def predict_compact(self, points: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """:meth:`predict` of a batch (B, N, 3) / (B, N), run on the valid points of all clouds gathered
        into one pass (the per-op cost is shared by the batch; no work on invalid points).

        Returns ``(labels (B, N) int64, deep (K, F), cloud (K,))``: the labels as :meth:`predict_cloud`
        gives them cloud by cloud, and the ``global_layer`` features of the K valid points with the cloud
        each belongs to, in row-major order (for :meth:`kept_features_compact`). No T-Net.
        """
        b, n = mask.shape
        enc = self.encoder
        flat = mask.reshape(b * n)
        where = flat.nonzero().squeeze(1)
        cloud = torch.div(where, n, rounding_mode="floor")
        outs = enc.mlp(points.reshape(b * n, 3)[where], 0, self.global_layer + 1)
        local, deep = outs[enc.local_layer], outs[-1]
        glob = deep.new_zeros(b, deep.shape[1]).scatter_reduce(0, cloud.unsqueeze(1).expand_as(deep), deep, "amax")
        labels = torch.zeros(b * n, dtype=torch.long, device=points.device)
        if self.screen_width:
            h = self.screen_local(local) + self.screen_global(glob)[cloud]
            passed = (self.screen_out(F.relu(self.screen_norm(h))).squeeze(-1) > self.screen_threshold).nonzero().squeeze(1)
        else:
            passed = torch.arange(where.numel(), device=points.device)
        if passed.numel():
            # the full head on the passed points' rows only; their local moments look at their cloud's
            # points, so the queries are padded per cloud for those alone
            pc = cloud[passed]
            moments = None
            if self.moments:
                counts = torch.bincount(pc, minlength=b)
                slot = torch.arange(passed.numel(), device=points.device) - (torch.cumsum(counts, 0) - counts)[pc]
                queries = points.new_zeros(b, int(counts.max()), 3)
                queries[pc, slot] = points.reshape(b * n, 3)[where[passed]]
                moments = self._moments(points, mask, queries)[pc, slot]
            logits = self._head_rows(local[passed], self.global_proj(glob)[pc], moments)
            labels[where[passed]] = logits.argmax(-1)
        return labels.reshape(b, n), deep, cloud

    def kept_features_compact(self, deep: torch.Tensor, cloud: torch.Tensor, keep: torch.Tensor, batch: int) -> torch.Tensor:
        """:meth:`kept_features` from :meth:`predict_compact`'s ``deep`` (K, F) and ``cloud`` (K,), with
        ``keep`` (K,) bool the kept ones: (batch, F_out), zeros for a cloud that keeps nothing."""
        x = deep[keep]
        outs = self.encoder.mlp(x, self.global_layer + 1)
        last = outs[-1] if outs else x
        index = cloud[keep].unsqueeze(1).expand(-1, last.shape[1])
        return last.new_zeros(batch, last.shape[1]).scatter_reduce(0, index, last, "amax")

    def _head_numpy(self, local: np.ndarray, glob: np.ndarray, points: np.ndarray, queries: np.ndarray) -> np.ndarray:
        """:meth:`_head`'s logits (K, C) of one cloud in numpy: ``local`` (K, F) at the ``queries`` (K, 3)
        among the cloud's valid ``points`` (N, 3), ``glob`` (G,)."""
        a = self._derived.get(self, self._numpy_layers)
        h = matmul(local, a["local_proj"][0]) + (a["local_proj"][1] + matmul(glob[None], a["global_proj"]))
        if self.moments:
            mom = _moments_of_arrays(points[None], None, queries[None], self.moments, MOMENT_BASE, MOMENT_PER_M)[0]
            h += matmul(dense_numpy(mom, a["moment"]), a["moment_proj"])
        if a["norm0"] is not None:
            h = layer_norm_numpy(h, *a["norm0"])
        h = np.maximum(h, 0.0, out=h)
        for layer in a["rest"]:
            h = dense_numpy(h, layer)
        return dense_numpy(h, a["out"], relu=False)

    def _numpy_layers(self) -> dict:
        """numpy views of the head's weights (see ``transforms._inference``)."""
        def view(t):
            return t.detach().numpy()

        return {
            "local_proj": (view(self.local_proj.weight).T, view(self.local_proj.bias)),
            "global_proj": view(self.global_proj.weight).T,
            "moment": layer_arrays(self.moment_mlp.linears[0], self.moment_mlp.norms[0]) if self.moments else None,
            "moment_proj": view(self.moment_proj.weight).T if self.moments else None,
            "norm0": ((view(self.norm0.weight), view(self.norm0.bias), self.norm0.eps)
                      if isinstance(self.norm0, nn.LayerNorm) else None),
            "rest": [layer_arrays(lin, norm) for lin, norm in zip(self.rest.linears, self.rest.norms)] if self.rest else [],
            "out": layer_arrays(self.out),
        }

    def kept_features(self, deep: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
        """(B, F) max pool of the encoder's LAST layer over the kept points (zeros where none), from the
        ``deep`` features :meth:`predict` returns; only the kept points run the remaining layers."""
        return self.encoder.compact_global(deep, keep, start=self.global_layer + 1)

    @classmethod
    def from_config(cls, config: dict) -> "PointSegNet":
        enc = PointNetEncoder(**config["encoder"])
        return cls(enc, config["head_widths"], config["num_classes"], config.get("moments", ()),
                   config.get("moment_width", 64), config.get("global_layer", -1), config.get("screen_width", 0),
                   config.get("screen_threshold", 0.0))
