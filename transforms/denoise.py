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

from pathlib import Path

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import Composite

from . import _native
from ._base import CloudTransform, cloud_batch_shape, unbounded_spec
from ._compact import valid_subset
from ._inference import DerivedWeights, all_true
from ._checks import check_cloud, check_int_at_least, check_keys, check_non_negative, check_positive
from .knn import knn_graph
from .weights_file import load_weights

__all__ = ["ScoreDenoise", "ScoreDenoiseNet", "score_denoise", "knn_graph", "WEIGHTS_PATH"]

WEIGHTS_PATH = Path(__file__).parent / "weights" / "denoise.pt"


def _flat_index(idx: torch.Tensor) -> torch.Tensor:
    """(B, M, k) per-cloud neighbour indices -> (B * M * k,) rows of the clouds' (B * M, C) flattening."""
    b, m, _ = idx.shape
    return idx.reshape(-1) if b == 1 else (idx + (torch.arange(b, device=idx.device) * m).view(b, 1, 1)).reshape(-1)


def _gather(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """values (B, M, C), idx (B, M, k) -> (B, M, k, C)."""
    b, m, k = idx.shape
    return values.reshape(-1, values.shape[-1]).index_select(0, _flat_index(idx)).view(b, m, k, -1)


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
        for name, value in (("k", k), ("width", width), ("layers", layers), ("hidden", hidden), ("window", window)):
            check_int_at_least(name, value, 1)
        for name, value in (("abs_scale", abs_scale), ("rel_scale", rel_scale), ("out_scale", out_scale),
                            ("ang_scale", ang_scale)):
            check_positive(name, value)
        check_non_negative("range_weight", range_weight)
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
        self._derived = DerivedWeights()  # the fused weights of denoise()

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

    def denoise(self, points: torch.Tensor, mask: torch.Tensor, steps: int = 2, step_size: float = 1.0,
                decay: float = 1.0) -> torch.Tensor:
        """:meth:`forward` for inference (no autograd), with the layers' weights fused: the input scales
        folded into the weights that read them, each EdgeConv's two maps in one matmul, and the score
        net's first layer merged into the last EdgeConv's matmul (~15% less time a scan). The same
        values to float rounding (tested); (B, M, 3) points, (B, M) mask -> (B, M, 3)."""
        b, m, _ = points.shape
        w, fused = self.width, self._derived.get(self, self._fuse)
        idx = knn_graph(self.graph_space(points), mask, self.k, self.window)
        flat_idx, k = _flat_index(idx), idx.shape[-1]
        p = points.reshape(b * m, 3).contiguous()
        rows = None
        if b > 1:  # a batch: run on the valid rows only (a valid point's neighbours are valid points)
            flat_mask = mask.reshape(b * m)
            if not all_true(flat_mask):
                rows = flat_mask.nonzero().squeeze(1)
                position = torch.zeros(b * m, dtype=torch.long, device=p.device)
                position[rows] = torch.arange(rows.numel(), device=p.device)
                flat_idx = position[flat_idx.view(b * m, k)[rows].reshape(-1)]
                p = p[rows]
        n = p.shape[0]
        lib = _native.library_for(p)
        if lib is not None:  # the gathers, means and maxes in compiled loops (the same values)
            cen = _native.neighbour_mean_offset(lib, p, flat_idx, k)
        else:
            cen = p.index_select(0, flat_idx).view(n, k, 3).mean(dim=1) - p  # mean neighbour offset
        inp = p
        for layer, (weight, bias) in enumerate(fused["layers"]):
            y = torch.addmm(bias, inp, weight)  # [neighbour part | centre part (| score_in's part)]
            if lib is not None:
                h = _native.gather_max_add_relu(lib, y, flat_idx, k, w)
            else:
                h = torch.relu_(y[:, :w].index_select(0, flat_idx).view(n, k, w).amax(dim=1) + y[:, w: 2 * w])
            if layer + 1 < self.n_layers:
                inp = torch.cat([inp, h], dim=-1)
        z0 = torch.addmm(y[:, 2 * w:], torch.cat([cen, h], dim=-1), fused["rest"])
        x = p
        for t in range(steps):
            z = z0 if t == 0 else torch.addmm(z0, x - p, fused["offset"])
            step = torch.addmm(fused["out_bias"], torch.relu(z), fused["out"])
            scale = step_size * decay**t
            x = x + step if scale == 1.0 else x + scale * step
        if rows is not None:
            out = points.reshape(b * m, 3).clone()
            out[rows] = x
            return out.view(b, m, 3)
        return torch.where(mask.unsqueeze(-1), x.view(b, m, 3), points)

    def _fuse(self) -> dict:
        """The fused weights of :meth:`denoise`, as (in, out) matrices for ``addmm``."""
        w, n = self.width, self.n_layers
        eye = torch.eye(3, dtype=self.score_in.weight.dtype, device=self.score_in.weight.device)
        to_p = torch.cat([eye / self.abs_scale, eye / self.rel_scale], 1)  # x = p @ to_p

        def reads_p(weight):  # a weight reading [x, rest] -> one reading [p, rest]
            return torch.cat([weight[:, :6] @ to_p.T, weight[:, 6:]], 1)

        si = self.score_in.weight  # (hidden, 6 + 3 + w * n): [x | centroid | h_1 .. h_n]
        layers = []
        for i, (centre, neigh) in enumerate(zip(self.centre, self.neigh)):
            wn, wc = reads_p(neigh.weight), reads_p(centre.weight)
            parts, biases = [wn, wc - wn], [torch.zeros_like(centre.bias), centre.bias]
            if i == n - 1:  # score_in's [x, h_1 .. h_{n-1}] part reads this layer's input too
                parts.append(reads_p(torch.cat([si[:, :6], si[:, 9: 9 + w * (n - 1)]], 1)))
                biases.append(self.score_in.bias)
            layers.append((torch.cat(parts, 0).T.contiguous(), torch.cat(biases)))
        rest = torch.cat([si[:, 6:9] / self.rel_scale, si[:, 9 + w * (n - 1):]], 1).T.contiguous()
        return {"layers": layers, "rest": rest,
                "offset": (self.score_offset.weight / self.rel_scale).T.contiguous(),
                "out": (self.score_out.weight * self.out_scale).T.contiguous(),
                "out_bias": self.score_out.bias * self.out_scale}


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
    dtype = next(model.parameters()).dtype
    # one cloud (an env step): run on its valid points only; the k-NN window keeps its minimum size
    subset = valid_subset(msk, model.window + 2 if model.window > 0 else 0) if msk.shape[0] == 1 else None
    msk_in, pts_in = (msk, pts) if subset is None else (msk[:, subset], pts[:, subset])
    all_valid = all_true(msk_in)  # of what the net sees: a subset topped up to the window holds invalid ones
    clean = pts_in if all_valid else torch.where(msk_in.unsqueeze(-1), pts_in, torch.zeros((), dtype=pts.dtype))
    with torch.no_grad():
        out = model.denoise(clean.to(dtype), msk_in, steps, step_size, decay).to(pts.dtype)
    if subset is not None:
        out = pts.index_copy(1, subset, out)  # the entries left out are invalid: kept as they are
    if not all_valid:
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
        """A transform with the weights of ``path`` (a ``score_denoise`` file, ``transforms.save_weights``);
        kwargs override the stored inference settings (steps, step_size, decay) and set in_keys/out_keys."""
        model, settings = load_denoiser(path)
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


def load_denoiser(path: str | Path) -> tuple[ScoreDenoiseNet, dict]:
    """``(model in eval mode, inference settings)`` of a ``score_denoise`` weights file (``weights_file``)."""
    blob = load_weights(path, "score_denoise")
    model = ScoreDenoiseNet(**blob["config"])
    model.load_state_dict(blob["state_dict"])
    return model.eval(), {k: v for k, v in blob["settings"].items() if k in INFERENCE_KEYS}
