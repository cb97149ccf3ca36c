"""Training of the ScoreDenoise network on (noisy, clean) scan pairs of a scan dataset (``uav-pretrain task=denoise``).

Each scan and its noise-free truth are downsampled as the RL pipeline does (voxel 0.15 m, M = 512,
``subsample="random"``, same seed). For a position x near an input point p_i the target score is
``s_gt(x) = -(x - mean of the target_k nearest clean points of x)`` (norm clipped at ``target_clip`` m), and
the loss is Luo & Hu's ``0.5 * |s_gt(x) - S(h_i, x - p_i)|^2`` averaged over valid points, at x = p_i and at
x on the way to the clean surface (x = p_i + a * s_gt(p_i) + small noise, a ~ U(0, 1)) so that later ascent
steps are trained too. Held-out metric: mean Chamfer distance (m^2) on the val split (scans with >= 32
valid points, as in ``uav_torchrl/bench/denoise_quality.py``) for 1-3 steps and step decays 0.5 / 1; the
best setting is stored with the weights.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import torch
from tqdm import tqdm
from transforms import ScoreDenoiseNet, save_weights

from .denoise_metrics import MIN_POINTS, chamfer, downsampled_pairs
from ..data import load_scans
from ..files.atomic import atomic_write_json

DEFAULTS = {
    "iterations": 1500,
    "batch_size": 16,
    "lr": 3e-3,
    "weight_decay": 0.0,
    "target_k": 1,
    "target_clip": 10.0,
    "offset_noise": 0.02,
    "val_scans": 600,
    "net": {},  # ScoreDenoiseNet kwargs: k, width, layers, hidden, window, ...
    "threads": 1,
    "log_every": 50,
}


def _target(x: torch.Tensor, c: torch.Tensor, cm: torch.Tensor, k: int, clip: float) -> torch.Tensor:
    d = torch.cdist(x, c).masked_fill(~cm.unsqueeze(1), math.inf)
    kk = min(k, c.shape[1])
    idx = d.topk(kk, dim=-1, largest=False).indices
    near = torch.gather(c.unsqueeze(1).expand(-1, x.shape[1], -1, -1), 2, idx.unsqueeze(-1).expand(-1, -1, -1, 3))
    s = near.mean(2) - x
    norm = s.norm(dim=-1, keepdim=True)
    return s * (clip / norm.clamp_min(clip))


def _pairs(td, seed: int, min_points: int = 1):
    p, m, c, cm = downsampled_pairs(td, seed=seed)
    keep = (m.sum(1) >= min_points) & (cm.sum(1) >= min_points)
    return p[keep], m[keep], c[keep], cm[keep]


STEP_OPTIONS = tuple((steps, decay) for decay in (0.5, 1.0) for steps in (1, 2, 3))


def evaluate(net: ScoreDenoiseNet, val, options=STEP_OPTIONS, step_size: float = 1.0) -> dict:
    """Mean Chamfer distance (m^2) of the noisy input and of the denoised clouds for each (steps, decay)."""
    p, m, c, cm = val
    net.eval()
    out = {"chamfer_noisy": float(torch.nanmean(chamfer(p, m, c, cm)))}
    with torch.no_grad():
        for steps, decay in options:
            parts = [net(p[i : i + 64], m[i : i + 64], steps, step_size, decay) for i in range(0, len(p), 64)]
            out[f"chamfer_steps{steps}_decay{decay}"] = float(torch.nanmean(chamfer(torch.cat(parts), m, c, cm)))
    net.train()
    return out


def train_denoise(data_dir: Path, out_dir: Path, params: dict, seed: int) -> dict:
    """Train a ScoreDenoiseNet on ``data_dir`` and write ``denoise.pt`` and ``denoise_metrics.json`` to
    ``out_dir`` (atomically). ``params`` override ``DEFAULTS``. Returns the metrics dict."""
    unknown = sorted(set(params) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"unknown denoise params {unknown}; valid: {sorted(DEFAULTS)}")
    cfg = {**DEFAULTS, **params}
    for name in ("iterations", "batch_size", "target_k", "val_scans", "threads", "log_every"):
        if int(cfg[name]) < 1:
            raise ValueError(f"params.{name} must be >= 1, got {cfg[name]}")
    torch.set_num_threads(int(cfg["threads"]))
    torch.manual_seed(seed)
    data_dir, out_dir = Path(data_dir), Path(out_dir)
    train = _pairs(load_scans(data_dir, "train").to_tensordict(), seed)
    val = _pairs(load_scans(data_dir, "val")[: int(cfg["val_scans"])].to_tensordict(), seed, MIN_POINTS)
    n = len(train[0])
    if n == 0 or len(val[0]) == 0:
        raise ValueError(f"{data_dir}: no training scan with valid points, or no val scan with >= {MIN_POINTS}")
    net = ScoreDenoiseNet(**dict(cfg["net"]))
    opt = torch.optim.Adam(net.parameters(), lr=float(cfg["lr"]), weight_decay=float(cfg["weight_decay"]))
    iters = int(cfg["iterations"])
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=float(cfg["lr"]), total_steps=iters, pct_start=0.1)
    gen = torch.Generator().manual_seed(seed)
    losses, start = [], time.perf_counter()
    bar = tqdm(range(iters), desc="denoise", unit="it")
    k, clip = int(cfg["target_k"]), float(cfg["target_clip"])
    for it in bar:
        idx = torch.randint(0, n, (int(cfg["batch_size"]),), generator=gen)
        p, m, c, cm = (t[idx] for t in train)
        s0 = _target(p, c, cm, k, clip)
        a = torch.rand(p.shape[0], p.shape[1], 1, generator=gen)
        offset = a * s0 + float(cfg["offset_noise"]) * torch.randn(p.shape, generator=gen)
        s1 = _target(p + offset, c, cm, k, clip)
        feats = net.features(p, m)
        err0 = (net.score(feats, None) - s0).square().sum(-1)
        err1 = (net.score(feats, offset) - s1).square().sum(-1)
        w = m.float()
        loss = 0.5 * ((err0 + err1) * w).sum() / (2 * w.sum().clamp_min(1))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        losses.append(loss.item())
        if (it + 1) % int(cfg["log_every"]) == 0 or it + 1 == iters:
            bar.set_postfix(loss=f"{sum(losses[-50:]) / len(losses[-50:]):.5f}")
    bar.close()
    metrics = evaluate(net, val)
    steps, decay = min(STEP_OPTIONS, key=lambda o: metrics[f"chamfer_steps{o[0]}_decay{o[1]}"])
    settings = {"steps": steps, "step_size": 1.0, "decay": decay}
    metrics.update({
        "best_steps": steps,
        "best_decay": decay,
        "chamfer_denoised": metrics[f"chamfer_steps{steps}_decay{decay}"],
        "chamfer_reduction": 1.0 - metrics[f"chamfer_steps{steps}_decay{decay}"] / metrics["chamfer_noisy"],
        "loss_first": sum(losses[:20]) / len(losses[:20]),
        "loss_last": sum(losses[-20:]) / len(losses[-20:]),
        "iterations": iters,
        "train_scans": n,
        "val_scans": int(len(val[0])),
        "seconds": round(time.perf_counter() - start, 1),
        "params": cfg,
        "seed": seed,
        "data": str(data_dir),
        "parameters": sum(p.numel() for p in net.parameters()),
    })
    save_weights(net, "score_denoise", out_dir / "denoise.pt", {"seed": seed, "data": str(data_dir), "chamfer": metrics},
                 settings=settings)
    atomic_write_json(out_dir / "denoise_metrics.json", metrics)
    metrics["files"] = [str(out_dir / "denoise.pt")]
    return metrics
