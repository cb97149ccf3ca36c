"""PointNet for masked, fixed-size clouds: the encoder (shared MLP + masked max pool) and a segmentation net.

``PointNetEncoder`` is "the pre-trained PointNet" of the project: it is trained inside
``PointSegNet`` (see ``uav_torchrl.models.segmentation_training``) and saved on its own, so that a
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

__all__ = ["PointNetEncoder", "PointSegNet", "load_pointnet_encoder", "masked_max_pool", "WEIGHTS_DIR"]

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
        (:meth:`finish` runs them, e.g. on a few points only). ``upto`` must be >= ``local_layer``.
        """
        x = torch.where(mask.unsqueeze(-1), points, 0.0)  # invalid points may hold NaN/inf
        if self.tnet is not None:
            x = self.tnet(x, mask)
        outs = self.mlp(x, 0, upto % len(self.widths) + 1)
        return outs[self.local_layer], outs[-1]

    def finish(self, deep: torch.Tensor, layer: int) -> torch.Tensor:
        """The last layer's per-point features from layer ``layer``'s output ``deep`` (..., widths[layer])."""
        layer = layer % len(self.widths)
        return deep if layer == len(self.widths) - 1 else self.mlp(deep, layer + 1)[-1]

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

    def compact_global(self, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """:meth:`global_features` of flat (B, N, in_dim) points and a bool (B, N) mask, unchecked and
        differentiable (a policy trains the encoder through it); no T-Net. Not vmappable (the number of
        valid points is data-dependent)."""
        b, n = mask.shape
        flat_mask = mask.reshape(b * n)
        last = self.mlp(points.reshape(b * n, self.in_dim)[flat_mask])[-1]  # (K, F), >= 0 (ReLU)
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


def local_moments(points: torch.Tensor, mask: torch.Tensor, scales, base: float = 0.15, per_m: float = 0.04,
                  queries: torch.Tensor | None = None) -> torch.Tensor:
    """Local shape features (B, N, 10 * len(scales)) of each point from its weighted neighbourhood.

    ``queries`` (B, K, 3), by default ``points``: the positions whose features are computed (B, K, ...),
    each over the neighbourhood of all valid ``points``; features of a query do not depend on the
    other queries, so a few queries cost K / N of the full pass.

    For each scale s, neighbour j of point i weighs ``max(0, 1 - |p_j - p_i|^2 / sigma_i^2)`` with
    ``sigma_i = s * max(base, per_m * |p_i|)`` (neighbourhoods grow with range like the ray spacing);
    only valid neighbours count. Features: log of the weight sum, the weighted mean offset / sigma_i (3)
    and the weighted covariance / sigma_i^2 (6: xx yy zz xy xz yz). All with matmuls (no kNN sort; a compact kernel, not exp,
    whose underflow is slow on CPU).
    ``points`` must be zero at invalid entries; ``mask`` may be ``None`` when all are valid.
    """
    qp = points if queries is None else queries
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
        h = self.local_proj(local) + self.global_proj(glob).unsqueeze(-2)
        if self.moments:
            x = points if mask is None else torch.where(mask.unsqueeze(-1), points, 0.0)
            h = h + self.moment_proj(self.moment_mlp(local_moments(x, mask, self.moments, queries=queries))[-1])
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
        screened-out points. With a screen and one cloud (B = 1) the full head runs on the points
        the screen passes only."""
        local, deep, glob = self._encode(points, mask)
        if not self.screen_width:
            return torch.where(mask, self._head(local, glob, points, mask).argmax(-1), 0), deep
        passed = (self._screen(local, glob) > self.screen_threshold) & mask
        if points.shape[0] != 1:
            return torch.where(passed, self._head(local, glob, points, mask).argmax(-1), 0), deep
        labels = torch.zeros(passed.shape, dtype=torch.long, device=points.device)
        idx = passed[0].nonzero().squeeze(1)
        if idx.numel():
            logits = self._head(local[:, idx], glob, points, mask, queries=points[:, idx])
            labels[:, idx] = logits.argmax(-1)
        return labels, deep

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
        labels = torch.zeros(points.shape[:2], dtype=torch.long, device=points.device)
        idx = (self._screen(local, glob)[0] > self.screen_threshold).nonzero().squeeze(1)
        if idx.numel():
            labels[:, idx] = self._head(local[:, idx], glob, points, None, queries=points[:, idx]).argmax(-1)
        return labels, deep

    def kept_features(self, deep: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
        """(B, F) max pool of the encoder's LAST layer over the kept points (zeros where none), from the
        ``deep`` features :meth:`predict` returns; only the kept points run the remaining layers."""
        b = keep.shape[0]
        if keep.shape[1] == 0:  # a cloud without points
            return deep.new_zeros(b, self.encoder.out_dim)
        if self.global_layer == len(self.encoder.widths) - 1:
            return masked_max_pool(deep, keep)
        if b == 1:
            if not bool(keep.any()):
                return deep.new_zeros(1, self.encoder.out_dim)
            return self.encoder.finish(deep[keep], self.global_layer).amax(dim=0, keepdim=True)
        last = self.encoder.finish(deep[keep], self.global_layer)  # (K, F), >= 0 (ReLU)
        cloud = torch.arange(b, device=keep.device).unsqueeze(1).expand_as(keep)[keep]
        index = cloud.unsqueeze(1).expand(-1, last.shape[1])
        return last.new_zeros(b, last.shape[1]).scatter_reduce_(0, index, last, "amax")

    @classmethod
    def from_config(cls, config: dict) -> "PointSegNet":
        enc = PointNetEncoder(**config["encoder"])
        return cls(enc, config["head_widths"], config["num_classes"], config.get("moments", ()),
                   config.get("moment_width", 64), config.get("global_layer", -1), config.get("screen_width", 0),
                   config.get("screen_threshold", 0.0))


def save_weights(module: nn.Module, kind: str, path: str | os.PathLike, meta: dict | None = None) -> Path:
    """Write ``{"kind", "config", "state_dict", "meta"}`` to ``path`` atomically (temp file + ``os.replace``).

    ``meta`` (plain numbers/strings/lists) records e.g. the preprocessing the net was trained with.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    state = {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}
    torch.save({"kind": kind, "config": module.config(), "state_dict": state, "meta": dict(meta or {})}, tmp)
    os.replace(tmp, path)
    return path


def load_weights(path: str | os.PathLike, kind: str) -> dict:
    """Read a weight file written by :func:`save_weights`; clear ``ValueError``s when missing or wrong."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(
            f"weights file {str(path)!r} not found; train one with `uav-pretrain task=segment` "
            f"(uav_torchrl.models.segmentation_training.train_segmentation) or pass another path"
        )
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unreadable file gets the same clear message
        raise ValueError(f"weights file {str(path)!r} could not be read: {err}") from err
    if not isinstance(blob, dict) or blob.get("kind") != kind or "state_dict" not in blob:
        got = blob.get("kind") if isinstance(blob, dict) else type(blob).__name__
        raise ValueError(f"weights file {str(path)!r} holds {got!r}, expected a {kind!r} file")
    return blob


def load_pointnet_encoder(path: str | os.PathLike | None = None) -> PointNetEncoder:
    """The pre-trained encoder (eval mode) from ``path``, by default ``transforms/weights/pointnet_encoder.pt``."""
    blob = load_weights(WEIGHTS_DIR / ENCODER_FILE if path is None else path, "pointnet_encoder")
    enc = PointNetEncoder(**blob["config"])
    enc.load_state_dict(blob["state_dict"])
    return enc.eval()
