"""Score-based point-cloud denoising (after Luo & Hu, ICCV 2021), sized for LiDAR scans and RL speed.

A feature extractor of densely connected EdgeConv layers on a k-NN graph gives every point a feature
``h_i``; a score network ``S(h_i, x - p_i)`` estimates the gradient of the log-density of
the clean surface at a position ``x`` near the input point ``p_i``, trained so that
``S ~ -(x - mean of the nearest clean points of x)``. Denoising is a few steps of gradient ascent
``x <- x + step_t * S(h_i, x - p_i)``, ``step_t = step_size * decay**t``, with no noise added.

Differences from the paper, for milliseconds instead of seconds and for LiDAR: features are computed once
per cloud on a static graph (k = 8 instead of a dynamic graph with k = 32), searched in a "ray space"
(direction, scaled range; ``ScoreDenoiseNet.graph_space``) with an approximate azimuth-window k-NN
(``knn_graph``); each EdgeConv's edge function is one linear map split into a centre and a neighbour part
(so the per-edge work is a gather, an add and a max); the score net is a 2-layer MLP fed once with the
features and per step with the offset; 1-3 steps replace the paper's 30.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import Composite

from ._base import CloudTransform, cloud_batch_shape, unbounded_spec
from ._compact import valid_subset
from ._checks import check_cloud, check_int_at_least, check_keys, check_non_negative, check_positive

__all__ = ["ScoreDenoise", "ScoreDenoiseNet", "score_denoise", "knn_graph", "WEIGHTS_PATH"]

WEIGHTS_PATH = Path(__file__).parent / "weights" / "denoise.pt"


def knn_graph(points: torch.Tensor, mask: torch.Tensor, k: int, window: int = 0) -> torch.Tensor:
    """Indices (B, M, k) of the k nearest valid points of every point (itself included).

    ``points`` (B, M, D) (D >= 2; the first two are x, y in the sensor frame) must be finite everywhere;
    invalid points are never neighbours: where fewer than k valid candidates exist, the missing neighbours
    are the point itself. ``window = 0`` is the exact k-NN
    (an M x M distance matrix); ``window = W > 0`` an approximate one for sensor-frame scans: points are
    sorted by azimuth around the sensor and each one's neighbours are searched among the W points nearest
    to it in that order (3D neighbours of a scan have close azimuths; on recorded scans, M = 512, W = 64
    finds ~0.9 of the exact 3D neighbours and is 2-3x faster, as ``topk`` over M x M dominates the cost).
    """
    b, m, dim = points.shape
    k = min(k, m)
    ar = torch.arange(m, device=points.device).view(1, m, 1)
    if window <= 0 or window + 1 >= m:
        d = torch.cdist(points, points).masked_fill(~mask.unsqueeze(1), math.inf)
        dist, idx = d.topk(k, dim=-1, largest=False, sorted=False)
        return torch.where(torch.isinf(dist), ar, idx)
    w, h = int(window), int(window) // 2
    if points.device.type == "cpu" and not points.requires_grad:
        return torch.from_numpy(_window_knn_numpy(points.detach().numpy(), mask.numpy(), min(k, w + 1), w))
    az = torch.atan2(points[..., 1], points[..., 0]).masked_fill(~mask, 10.0)  # invalid ones sort last
    # stable: rays of one LiDAR column share an azimuth, and a stable order makes the window the same
    # whether or not the invalid points are in the array (see valid_subset)
    order = az.argsort(dim=1, stable=True)
    ps = points.transpose(1, 2).gather(2, order.unsqueeze(1).expand(-1, dim, -1))  # (b, dim, m), contiguous
    ms = mask.gather(1, order)
    pad = torch.cat([ps.new_zeros(b, dim, h), ps, ps.new_zeros(b, dim, w - h)], 2)
    pm = torch.cat([ms.new_zeros(b, h), ms, ms.new_zeros(b, w - h)], 1)
    d = (pad.unfold(2, w + 1, 1)[:, :, :m] - ps.unsqueeze(-1)).square_().sum(1)  # (b, m, w + 1)
    d = d.masked_fill_(~pm.unfold(1, w + 1, 1)[:, :m], math.inf)
    dist, j = _k_smallest(d, min(k, w + 1))
    nbr = torch.where(torch.isinf(dist), ar, (j + ar - h).clamp_(0, m - 1))
    orig = order.gather(1, nbr.reshape(b, -1)).view(b, m, -1)
    return torch.empty_like(orig).scatter_(1, order.unsqueeze(-1).expand_as(orig), orig)


_FAR = 1e15  # where the numpy search parks invalid points: squared distances ~1e30, finite in float32


def _window_knn_numpy(p: np.ndarray, valid: np.ndarray, k: int, w: int) -> np.ndarray:
    """:func:`knn_graph`'s azimuth-window search in numpy (its per-op cost is a fraction of torch's on
    these small arrays): (B, M, D) points, (B, M) bool -> (B, M, k) int64 indices. The same search;
    invalid points and the window's padding sit at ``_FAR``, so they lose every comparison with a valid
    candidate, and where picked for want of one, become the point itself, as in the torch search."""
    b, m, dim = p.shape
    h = w // 2
    az = np.where(valid, np.arctan2(p[..., 1], p[..., 0]), np.float32(10.0))  # invalid ones sort last
    order = np.argsort(az, axis=1, kind="stable")  # stable: see knn_graph
    pad = np.full((b, dim, m + w), _FAR, dtype=p.dtype)  # coordinate-major: ~5x faster arithmetic below
    ps = pad[:, :, h : h + m]
    ps[...] = np.take_along_axis(p, order[..., None], axis=1).transpose(0, 2, 1)
    all_valid = bool(valid.all())
    if not all_valid:
        vs = np.zeros((b, m + w), dtype=bool)  # validity in the padded sorted order
        vs[:, h : h + m] = np.take_along_axis(valid, order, axis=1)
        ps[np.broadcast_to(~vs[:, None, h : h + m], ps.shape)] = _FAR
    st = pad.strides
    win = np.lib.stride_tricks.as_strided(pad, (b, dim, m, w + 1), (st[0], st[1], st[2], st[2]), writeable=False)
    d = np.square(win - ps[..., None]).sum(axis=1)  # (b, m, w + 1)
    j = _k_smallest(torch.from_numpy(d), k)[1].numpy()  # window positions 0..w
    pos = np.arange(m).reshape(1, m, 1)
    nbr = np.clip(j + pos - h, 0, m - 1)
    # all valid: the cloud is larger than the window, so every row has > k real candidates; otherwise an
    # invalid pick (padding or an invalid point) means too few valid candidates: the point itself
    if not all_valid:
        missing = ~np.take_along_axis(vs, (j + pos).reshape(b, -1), axis=1).reshape(j.shape)
        nbr = np.where(missing, pos, nbr)
    orig = np.take_along_axis(order, nbr.reshape(b, -1), axis=1).reshape(b, m, -1)
    out = np.empty_like(orig)
    if b == 1:
        out[0, order[0]] = orig[0]
    else:
        np.put_along_axis(out, np.broadcast_to(order[..., None], orig.shape), orig, axis=1)
    return out


def _k_smallest(d: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``(values, indices)`` of the k smallest entries of each row of ``d`` (..., W), indices ascending.

    On the CPU, rows whose k-th smallest value is finite and not tied are selected with numpy's
    ``partition`` (about half the time of ``topk`` on 512 x 65 rows); the others go through ``topk``.
    Ascending indices make the choice independent of which rows took which route.
    """
    if d.device.type != "cpu" or d.requires_grad or d.numel() == 0:
        dist, j = d.topk(k, dim=-1, largest=False, sorted=False)
        j, order = j.sort(dim=-1)
        return dist.gather(-1, order), j
    dn = d.detach().contiguous().numpy()
    w = dn.shape[-1]
    kth = np.partition(dn, k - 1, axis=-1)[..., k - 1 : k]
    sel = dn <= kth  # at least k per row; exactly k everywhere when the total is
    flat = np.flatnonzero(sel)
    if flat.size == sel.size // w * k and np.isfinite(kth).all():  # the common case: one pass, no per-row work
        rows = flat.size // k
        j = (flat.reshape(rows, k) - (np.arange(rows) * w)[:, None]).reshape(*dn.shape[:-1], k)
        return torch.from_numpy(dn.reshape(-1)[flat].reshape(j.shape)), torch.from_numpy(j)
    ok = (np.count_nonzero(sel, axis=-1) == k) & np.isfinite(kth[..., 0])  # some row is not: mixed routes
    j = np.empty((*dn.shape[:-1], k), dtype=np.int64)
    j[ok] = np.nonzero(sel[ok])[-1].reshape(-1, k)
    rest = torch.from_numpy(np.ascontiguousarray(dn[~ok])).topk(k, dim=-1, largest=False, sorted=False).indices
    j[~ok] = rest.sort(dim=-1).values.numpy()
    return torch.from_numpy(np.take_along_axis(dn, j, -1)), torch.from_numpy(j)


def _gather(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """values (B, M, C), idx (B, M, k) -> (B, M, k, C)."""
    b, m, k = idx.shape
    flat = idx.reshape(-1) if b == 1 else (idx + (torch.arange(b, device=idx.device) * values.shape[1]).view(b, 1, 1)).view(-1)
    return values.reshape(-1, values.shape[-1]).index_select(0, flat).view(b, m, k, -1)


class ScoreDenoiseNet(nn.Module):
    """Feature extractor (dense EdgeConv on a k-NN graph) + score network.

    In: ``features(points, mask)`` with points (B, M, 3) finite (metres, sensor frame) and mask (B, M) bool
    -> per-point features (B, M, F). ``score(feats, offset)`` with offset = x - p (B, M, 3) -> score (B, M, 3)
    in metres (the displacement towards the clean surface). ``forward(points, mask, steps, step_size,
    decay)`` -> denoised points (B, M, 3) (invalid points returned unchanged).
    """

    def __init__(self, k: int = 8, width: int = 32, layers: int = 2, hidden: int = 64, window: int = 64,
                 abs_scale: float = 10.0, rel_scale: float = 0.3, out_scale: float = 0.3,
                 ang_scale: float = 10.0, range_weight: float = 0.2):
        super().__init__()
        self.window = int(window)
        self.ang_scale, self.range_weight = float(ang_scale), float(range_weight)
        self.config = {"k": int(k), "width": int(width), "layers": int(layers), "hidden": int(hidden),
                       "window": self.window, "ang_scale": self.ang_scale, "range_weight": self.range_weight,
                       "abs_scale": float(abs_scale), "rel_scale": float(rel_scale), "out_scale": float(out_scale)}
        self.k, self.width, self.n_layers = int(k), int(width), int(layers)
        self.abs_scale, self.rel_scale, self.out_scale = float(abs_scale), float(rel_scale), float(out_scale)
        # EdgeConv l: h_i' = relu(max_j [A h_i + B (h_j - h_i)] + c) = relu(max_j [(A - B) h_i + B h_j] + c)
        dims = [6] + [width] * layers  # layer 0 reads (x_i / abs_scale, x_i / rel_scale)
        self.centre = nn.ModuleList(nn.Linear(sum(dims[: i + 1]), width) for i in range(layers))
        self.neigh = nn.ModuleList(nn.Linear(sum(dims[: i + 1]), width, bias=False) for i in range(layers))
        self.feat_dim = 6 + 3 + width * layers  # dense: input, centroid offset, every layer
        self.score_in = nn.Linear(self.feat_dim, hidden)
        self.score_offset = nn.Linear(3, hidden, bias=False)
        self.score_out = nn.Linear(hidden, 3)

    def graph_space(self, points: torch.Tensor) -> torch.Tensor:
        """Where neighbours are searched: (ray direction * ang_scale, range * range_weight), so that a
        point's neighbours are the angularly close points closest in range (LiDAR noise is along the ray:
        a spurious return in free space still gets the surface behind it as neighbours)."""
        r = points.norm(dim=-1, keepdim=True)
        return torch.cat([points * (self.ang_scale / r.clamp_min(1e-6)), r * self.range_weight], dim=-1)

    def features(self, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        idx = knn_graph(self.graph_space(points), mask, self.k, self.window)
        x = torch.cat([points / self.abs_scale, points / self.rel_scale], dim=-1)
        centroid = _gather(points, idx).mean(dim=2) - points  # mean neighbour offset (a surface normal cue)
        feats = [x, centroid / self.rel_scale]
        h = x
        for layer, (centre, neigh) in enumerate(zip(self.centre, self.neigh)):
            v = neigh(h)
            h_new = torch.relu(_gather(v, idx).amax(dim=2) + centre(h) - v)
            feats.append(h_new)
            if layer + 1 < self.n_layers:
                h = torch.cat([h, h_new], dim=-1)  # dense connections
        return torch.cat(feats, dim=-1)

    def score(self, feats: torch.Tensor, offset: torch.Tensor | None = None, z0: torch.Tensor | None = None) -> torch.Tensor:
        """Score at ``p + offset``; ``z0 = self.score_in(feats)`` may be passed to reuse it across steps."""
        z = self.score_in(feats) if z0 is None else z0
        if offset is not None:
            z = z + self.score_offset(offset / self.rel_scale)
        return self.score_out(torch.relu(z)) * self.out_scale

    def forward(self, points: torch.Tensor, mask: torch.Tensor, steps: int = 2, step_size: float = 1.0,
                decay: float = 1.0) -> torch.Tensor:
        feats = self.features(points, mask)
        z0 = self.score_in(feats)
        x = points
        for t in range(steps):
            x = x + (step_size * decay**t) * self.score(feats, None if t == 0 else x - points, z0)
        return torch.where(mask.unsqueeze(-1), x, points)


def _check_model(model) -> ScoreDenoiseNet:
    if not isinstance(model, ScoreDenoiseNet):
        raise ValueError(f"model must be a ScoreDenoiseNet (e.g. ScoreDenoise.pretrained().model), got {type(model)}")
    return model


def score_denoise(points: torch.Tensor, mask: torch.Tensor | None, model: ScoreDenoiseNet, steps: int = 2,
                  step_size: float = 1.0, decay: float = 1.0) -> torch.Tensor:
    """Denoise fixed-size clouds by a few steps of score ascent (no gradients are kept).

    Args:
        points: (..., M, 3) float, sensor frame, metres; any leading batch dims.
        mask: (..., M) bool (True = valid), or ``None`` for all valid. Invalid points are returned as they
            are and are never anyone's neighbour; valid points must be finite.
        model: a trained ``ScoreDenoiseNet``.
        steps: ascent steps (>= 0; 0 returns the input). step_size, decay: step t moves by
            ``step_size * decay**t`` times the predicted score. The score is trained as the displacement to
            the surface, so step 1 with decay 1 (the shipped setting, best on held-out scans) jumps there
            and the next steps correct; decay 0.5 (a decaying ascent) was measured worse.

    Returns:
        (..., M, 3) denoised points, the dtype and device of ``points``.
    """
    model = _check_model(model)
    steps = check_int_at_least("steps", steps, 0)
    step_size = check_positive("step_size", step_size)
    decay = check_non_negative("decay", decay)
    mask = check_cloud(points, mask)
    if steps == 0 or points.shape[-2] == 0 or points.numel() == 0:
        return points.clone()
    batch, m = points.shape[:-2], points.shape[-2]
    pts = points.reshape(-1, m, 3)
    msk = mask.reshape(-1, m)
    param = next(model.parameters())
    clean = torch.where(msk.unsqueeze(-1), pts, torch.zeros((), dtype=pts.dtype, device=pts.device))
    # one cloud (an env step): run on its valid points only; the k-NN window keeps its minimum size
    subset = valid_subset(msk, model.window + 2 if model.window > 0 else 0) if msk.shape[0] == 1 else None
    with torch.no_grad():
        if subset is None:
            out = model(clean.to(param.dtype), msk, steps, step_size, decay).to(pts.dtype)
        else:
            out = pts.clone()
            out[:, subset] = model(clean[:, subset].to(param.dtype), msk[:, subset], steps, step_size, decay).to(pts.dtype)
    if not bool(msk.all()):
        out = torch.where(msk.unsqueeze(-1), out, pts)  # the originals, whatever invalid points held
    return out.reshape(*batch, m, 3)


class ScoreDenoise(CloudTransform):
    """Score-based denoising of a fixed-size masked cloud (TorchRL transform).

    In: ``in_keys = [points, mask]``, default ``[("lidar", "points_ds"), ("lidar", "mask_ds")]``, of
    shapes (..., M, 3) float and (..., M) bool (the output of ``VoxelDownsample``). Out: ``out_keys =
    [points_dn]``, default ``[("lidar", "points_dn")]``, (..., M, 3): valid points moved towards the clean
    surface, invalid ones unchanged (same mask). Runs on step, reset and ``forward``; the new key gets an
    ``Unbounded`` spec. ``ScoreDenoise.pretrained()`` loads the shipped weights (``weights/denoise.pt``);
    ``ScoreDenoise.from_file(path)`` others written by ``uav-pretrain task=denoise``.
    """

    def __init__(self, model: ScoreDenoiseNet, steps: int = 2, step_size: float = 1.0, decay: float = 1.0,
                 in_keys=None, out_keys=None, window: int | None = None):
        self.steps = check_int_at_least("steps", steps, 0)
        self.step_size = check_positive("step_size", step_size)
        self.decay = check_non_negative("decay", decay)
        in_keys = check_keys("in_keys", in_keys or [("lidar", "points_ds"), ("lidar", "mask_ds")], 2)
        out_keys = check_keys("out_keys", out_keys or [("lidar", "points_dn")], 1)
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        self.model = _check_model(model).eval()
        if window is not None:  # k-NN search window (0 = exact); smaller is faster, see knn_graph
            self.model.window = check_int_at_least("window", window, 0)
        for p in self.model.parameters():
            p.requires_grad_(False)

    @classmethod
    def from_file(cls, path: str | Path, **kwargs) -> "ScoreDenoise":
        """A transform with the weights of ``path`` (a file saved by ``save_weights``); kwargs override the
        stored inference settings (steps, step_size, decay) and set in_keys/out_keys."""
        model, settings = load_weights(path)
        return cls(model, **{**settings, **kwargs})

    @classmethod
    def pretrained(cls, **kwargs) -> "ScoreDenoise":
        """The shipped weights, ``transforms/weights/denoise.pt``."""
        return cls.from_file(WEIGHTS_PATH, **kwargs)

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        points = self._get(tensordict, self.in_keys[0])
        if points is None:
            return tensordict
        mask = self._get(tensordict, self.in_keys[1])
        out = score_denoise(points, mask, self.model, self.steps, self.step_size, self.decay)
        tensordict.set(self.out_keys[0], out)
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = self._in_spec(observation_spec, self.in_keys[0])
        batch = cloud_batch_shape(spec, self.in_keys[0], type(self).__name__)
        observation_spec[self.out_keys[0]] = unbounded_spec((*batch, spec.shape[-2], 3), spec.dtype, spec.device)
        return observation_spec

    def extra_repr(self) -> str:
        return (f"steps={self.steps}, step_size={self.step_size}, decay={self.decay}, window={self.model.window}, "
                f"net={self.model.config}")


INFERENCE_KEYS = ("steps", "step_size", "decay")


def save_weights(model: ScoreDenoiseNet, path: str | Path, settings: dict | None = None, meta: dict | None = None) -> dict:
    """The payload stored by ``torch.save``: net config, state dict, inference settings, meta (the caller
    writes it, atomically)."""
    settings = {k: v for k, v in (settings or {}).items() if k in INFERENCE_KEYS}
    return {"format": "score_denoise/1", "config": dict(model.config), "state_dict": model.state_dict(),
            "settings": settings, "meta": dict(meta or {})}


def load_weights(path: str | Path) -> tuple[ScoreDenoiseNet, dict]:
    """``(model, inference settings)`` from a weights file; clear errors for a missing or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"denoiser weights {str(path)!r} not found; train them with `uav-pretrain task=denoise data=...` "
            f"and copy the produced denoise.pt there"
        )
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # a corrupt or foreign file
        raise ValueError(f"{path}: not a ScoreDenoise weights file ({type(exc).__name__}: {exc})") from None
    if not isinstance(payload, dict) or payload.get("format") != "score_denoise/1":
        raise ValueError(f"{path}: not a ScoreDenoise weights file (no 'format': 'score_denoise/1')")
    model = ScoreDenoiseNet(**payload["config"])
    model.load_state_dict(payload["state_dict"])
    return model.eval(), dict(payload.get("settings", {}))
