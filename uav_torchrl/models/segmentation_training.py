"""Train the PointNet segmentation net (background / gate / drone, and obstacle with ``classes``) on recorded
scans; IoU metrics, also per distance bin.

Preprocessing is what ``PointSegmentation`` sees in the pipeline: ``VoxelDownsample`` of the NOISY scan
to ``num_points`` centroids (grid origin (0, 0, 0), ``subsample="random"``).

Labels of the raw noisy points: the truth label of the point's ray, except a return farther than
``spurious_m`` from its ray's truth point, or one on a ray that hit nothing (truth -1, mask 1): those
are sensor artefacts (spurious returns) and count as background (0), which is what the keep-mask
should drop. Label of a voxel centroid: the MAJORITY label of the noisy points in its voxel; ties go to
the rarer class (drone > gate > background). A centroid whose voxel cannot be matched (float rounding
at a cell boundary; none seen in practice) is ignored (-1) in loss and metrics.

The net is ``transforms.segnet.PointSegNet``: a plain PointNet encoder plus, by default, local-shape
features (``moments``; without them far gates and drones were much worse, at half the CPU cost).
Loss: cross-entropy weighted by ``freq ** -class_weight_power``; Adam with a one-cycle schedule; yaw
and roll/pitch augmentation. Metrics are IoUs over the valid downsampled points of ALL held-out scans
pooled (not a per-scan mean). The shipped ``pointnet_encoder.pt`` came from these DEFAULTS:
``uav-dataset seed=7 out=DATA`` (conf/dataset.yaml: 4,000 train / 1,000 val scans, 768 rays, random tracks,
the rival started 1-12 m ahead per episode) then ``uav-pretrain task=segment data=DATA`` (seed 0); the
shipped ``segment.pt`` is that net fine-tuned with the encoder frozen (``init``, ``freeze_encoder``) on
16,000 more scans (``extra_train``, ``drone_repeat=3``): the commands are in BENCHMARKS.md.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import torch
from torch.nn import functional as F
from tqdm import tqdm

from transforms import (ENCODER_FILE, SEGMENT_CLASSES, SEGMENT_FILE, PointNetEncoder, PointSegNet, load_segmentation_model,
                        ransac_ground_mask, save_weights, voxel_downsample)

__all__ = ["DEFAULTS", "train_segmentation", "prepare_split", "confusion", "iou_from_confusion", "ground_removal_iou"]

DEFAULTS = {
    "epochs": 12,
    "lr": 2e-3,
    "batch_size": 32,
    "num_points": 512,
    "voxel_size": 0.15,
    "widths": (64, 128, 256),
    "head_widths": (128, 64),
    "moments": (1.0, 3.0),  # local-shape feature scales of PointSegNet; () = plain PointNet (half the cost)
    "class_weight_power": 0.25,  # weight_c = freq_c ** -power (normalised): gates and drones are rare
    "augment_yaw_deg": 10.0,  # random rotation about the body z axis during training
    "augment_tilt_deg": 15.0,  # random roll and pitch (each uniform in +-this) during training
    "spurious_m": 0.3,
    "max_train": None,  # cap on scans per split (None = all)
    "max_val": None,
    "threads": 1,
    "extra_train": (),  # more dataset directories whose train/ splits join the training scans
    "drone_repeat": 1,  # scans holding a drone point are seen this many times per epoch
    "init": None,  # a segment.pt to start from (fine-tuning) instead of a random init
    "global_layer": None,  # encoder layer of the global feature (None: the init's, else the last)
    "screen_width": None,  # > 0: a moment-free screen head (None: the init's, else 0); see PointSegNet
    "screen_recall": 0.999,  # the screen's threshold keeps this share of the training gate/drone points
    "screen_pos_weight": 10.0,  # BCE weight of gate/drone points in the screen's loss
    "freeze_encoder": False,  # keep the PointNet encoder fixed: pointnet_encoder.pt stays the same file
    # the classes, in truth-label order (sim/lidar.py); a truth label beyond them counts as background.
    # ["background", "gate", "drone", "obstacle"] learns the obstacles' own class (obstacles=static|dynamic data)
    "classes": SEGMENT_CLASSES,
}
CLASSES = SEGMENT_CLASSES
NUM_CLASSES = len(CLASSES)
ALL_CLASSES = ("background", "gate", "drone", "obstacle")  # the truth labels 0..3 of sim/lidar.py
DISTANCE_BINS_M = (0.0, 5.0, 10.0, 20.0, 40.0)  # the per-distance IoU's bins (range of the downsampled point)


def _load(data_dir: Path, split: str):
    from ..data.scans import load_scans

    return load_scans(data_dir, split)


def point_labels(points, mask, truth_points, truth_labels, spurious_m: float, num_classes: int = NUM_CLASSES) -> torch.Tensor:
    """(B, R) labels of the noisy returns: the truth label, background (0) for spurious returns and for
    labels beyond ``num_classes`` (an obstacle for a net without that class), -1 where mask is False."""
    far = (points - truth_points).norm(dim=-1) > spurious_m
    lab = torch.where((truth_labels < 0) | (truth_labels >= num_classes) | far, 0, truth_labels)
    return torch.where(mask, lab, -1)


def voxel_labels(points, labels, centroids, cmask, voxel_size: float) -> torch.Tensor:
    """Majority label (B, M) of the noisy points (B, R, 3) in the voxel of each centroid (B, M, 3)."""
    b = points.shape[0]
    valid = labels >= 0
    cp = torch.floor(points.double() / voxel_size).long()
    cc = torch.floor(centroids.double() / voxel_size).long()
    lo = torch.minimum(cp[valid].amin(0), cc[cmask].amin(0)) if bool(valid.any()) else torch.zeros(3, dtype=torch.long)
    k = int(torch.maximum(cp[valid].amax(0), cc[cmask].amax(0)).sub(lo).max()) + 2 if bool(valid.any()) else 2
    if b * k**3 >= 2**62:
        raise ValueError(f"voxel_size={voxel_size} is too small for these clouds ({k} cells per axis)")

    def keys(c):  # one linear key per (scan, cell); centroids of out-of-range cells never match
        c = (c - lo).clamp(0, k - 1)
        return ((torch.arange(b).view(b, 1) * k + c[..., 0]) * k + c[..., 1]) * k + c[..., 2]

    pk = keys(cp)[valid]
    ukey, inv = torch.unique(pk, return_inverse=True)
    num_classes = max(NUM_CLASSES, int(labels.max()) + 1 if labels.numel() else 0)
    counts = torch.zeros(ukey.numel(), num_classes).index_add_(0, inv, F.one_hot(labels[valid], num_classes).float())
    rarer = torch.tensor([0.0, 0.1, 0.3, 0.2, 0.4, 0.5][:num_classes])  # ties -> the rarer class: drone > obstacle > gate
    major = (counts + rarer).argmax(dim=1)
    ck = keys(cc)
    pos = torch.searchsorted(ukey, ck.reshape(-1)).clamp_max(ukey.numel() - 1).view_as(ck)
    hit = (ukey[pos] == ck) & cmask
    return torch.where(hit, major[pos], -1)


def prepare_split(scans, num_points: int, voxel_size: float, spurious_m: float = 0.3, limit=None, chunk: int = 256,
                  num_classes: int = NUM_CLASSES):
    """Downsampled clouds and voxel labels (of ``num_classes`` classes) of a split: ``(points (N,M,3), mask
    (N,M), labels (N,M))``."""
    n = len(scans) if limit is None else min(len(scans), int(limit))
    pts, msk, lab = [], [], []
    for i in range(0, n, chunk):
        s = scans[i : min(n, i + chunk)]
        p, m = s["points"].clone(), s["mask"].clone()
        plab = point_labels(p, m, s["truth_points"], s["truth_labels"], spurious_m, num_classes)
        c, cm = voxel_downsample(p, m, voxel_size, num_points, subsample="random", seed=0)
        pts.append(c)
        msk.append(cm)
        lab.append(voxel_labels(p, plab, c, cm, voxel_size))
    return torch.cat(pts), torch.cat(msk), torch.cat(lab)


def confusion(pred: torch.Tensor, target: torch.Tensor, num_classes: int = NUM_CLASSES) -> torch.Tensor:
    """(C, C) counts [target, pred] over the entries where target >= 0."""
    ok = target >= 0
    idx = target[ok] * num_classes + pred[ok]
    return torch.bincount(idx, minlength=num_classes * num_classes).view(num_classes, num_classes)


def iou_from_confusion(conf: torch.Tensor) -> list[float]:
    tp = conf.diag().double()
    denom = conf.sum(0).double() + conf.sum(1).double() - tp
    return [float(t / d) if d > 0 else float("nan") for t, d in zip(tp, denom)]


def predict(model: PointSegNet, points, mask, batch_size: int = 256) -> torch.Tensor:
    """Argmax labels (N, M) of flat clouds, batched, no grad."""
    model.eval()
    out = []
    with torch.no_grad():
        for i in range(0, len(points), batch_size):
            out.append(model.predict(points[i : i + batch_size], mask[i : i + batch_size])[0])
    return torch.cat(out) if out else torch.zeros(0, points.shape[1], dtype=torch.long)


def evaluate(model, points, mask, labels, classes=CLASSES) -> dict:
    """Held-out IoU per class (pooled over all scans), their mean, and per class and distance bin
    (``iou_by_distance``: bin label -> class -> IoU, the range of the downsampled point from the sensor)."""
    pred = predict(model, points, mask)
    target = torch.where(mask, labels, -1)
    ious = iou_from_confusion(confusion(pred, target, len(classes)))
    res = {f"{c}_iou": v for c, v in zip(classes, ious)}
    res["miou"] = sum(ious) / len(ious)
    rng = points.norm(dim=-1)
    res["iou_by_distance"] = {}
    for lo, hi in zip(DISTANCE_BINS_M[:-1], DISTANCE_BINS_M[1:]):
        inside = (rng >= lo) & (rng < hi)
        conf = confusion(pred[inside], target[inside], len(classes))
        res["iou_by_distance"][f"{lo:g}-{hi:g} m"] = {
            c: v for c, v in zip(classes, iou_from_confusion(conf))} | {"points": {c: int(conf[k].sum()) for k, c in enumerate(classes)}}
    return res


def ground_removal_iou(points, mask, labels, distance_threshold: float = 0.1, chunk: int = 256) -> dict:
    """Baseline: ``ransac_ground_mask`` keeps non-ground points = predicted "gate or drone" (object)."""
    keep = torch.cat([ransac_ground_mask(points[i : i + chunk], mask[i : i + chunk], distance_threshold,
                                         up=(0.0, 0.0, 1.0))[0] for i in range(0, len(points), chunk)])
    target = torch.where(mask & (labels >= 0), (labels > 0).long(), -1)
    ious = iou_from_confusion(confusion(keep.long(), target, 2))
    return {"background_iou": ious[0], "object_iou": ious[1]}


def _class_weights(labels: torch.Tensor, power: float, num_classes: int = NUM_CLASSES) -> torch.Tensor:
    counts = torch.bincount(labels[labels >= 0], minlength=num_classes).double().clamp_min(1)
    w = (counts / counts.sum()) ** (-power)
    return (w / w.mean()).float()


def _screen_loss(screen: torch.Tensor, target: torch.Tensor, pos_weight: float) -> torch.Tensor:
    """BCE of the screen's "gate or drone" logit over the labelled points (B*N,), target -1 ignored."""
    ok = target >= 0
    return F.binary_cross_entropy_with_logits(screen[ok], (target[ok] > 0).float(),
                                              pos_weight=torch.tensor(pos_weight))


def _screen_logits(model: PointSegNet, points, mask, batch_size: int = 256) -> torch.Tensor:
    model.eval()
    with torch.no_grad():
        return torch.cat([model.outputs(points[i : i + batch_size], mask[i : i + batch_size])["screen"]
                          for i in range(0, len(points), batch_size)])


def screen_threshold(model: PointSegNet, points, mask, labels, recall: float) -> float:
    """The screen logit threshold that passes ``recall`` of the gate/drone points of these (training) scans."""
    logits = _screen_logits(model, points, mask)
    pos = logits[mask & (labels > 0)]
    if pos.numel() == 0:
        return 0.0
    return float(torch.quantile(pos.double(), 1.0 - recall)) - 1e-6


def screen_stats(model: PointSegNet, points, mask, labels) -> dict:
    """How much the screen passes on held-out scans: recall of gate/drone points and the share of all valid points."""
    passed = (_screen_logits(model, points, mask) > model.screen_threshold) & mask
    obj = mask & (labels > 0)
    return {"threshold": model.screen_threshold, "object_recall": float(passed[obj].float().mean()),
            "passed_share": float(passed[mask].float().mean()),
            "passed_per_scan": float(passed.sum(1).float().mean())}


def _augment(points: torch.Tensor, yaw_deg: float, tilt_deg: float, gen: torch.Generator) -> torch.Tensor:
    """Rotate each body-frame cloud by a random yaw and roll/pitch: the same world seen at another attitude."""
    if yaw_deg <= 0 and tilt_deg <= 0:
        return points
    b = points.shape[0]
    ang = (torch.rand(b, 3, generator=gen) * 2 - 1) * torch.tensor([math.radians(tilt_deg)] * 2 + [math.radians(yaw_deg)])
    c, s = ang.cos(), ang.sin()
    one, zero = torch.ones(b), torch.zeros(b)
    rx = torch.stack([one, zero, zero, zero, c[:, 0], -s[:, 0], zero, s[:, 0], c[:, 0]], -1).view(b, 3, 3)
    ry = torch.stack([c[:, 1], zero, s[:, 1], zero, one, zero, -s[:, 1], zero, c[:, 1]], -1).view(b, 3, 3)
    rz = torch.stack([c[:, 2], -s[:, 2], zero, s[:, 2], c[:, 2], zero, zero, zero, one], -1).view(b, 3, 3)
    return points @ (rz @ ry @ rx).transpose(1, 2)


def _initial_model(p: dict) -> PointSegNet:
    """A fresh ``PointSegNet`` of the params' sizes, or the ``init`` file's net (its own sizes) to fine-tune.

    ``global_layer`` / ``screen_width`` given with ``init`` change its architecture: the init's weights
    whose shapes still fit are copied (a new global layer re-learns ``global_proj``; a screen starts fresh).
    """
    arch = {k: p[k] for k in ("global_layer", "screen_width") if p[k] is not None}
    num_classes = len(p["classes"])
    if p["init"] is None:
        model = PointSegNet(PointNetEncoder(widths=tuple(p["widths"])), tuple(p["head_widths"]), num_classes,
                            moments=tuple(p["moments"]), **arch)
    else:
        base = load_segmentation_model(p["init"])
        model = PointSegNet.from_config({**base.config(), **arch, "num_classes": num_classes})
        own = model.state_dict()
        fits = {k: v for k, v in base.state_dict().items() if k in own and own[k].shape == v.shape}
        for k in ("out.weight", "out.bias"):  # a new class: the init's classes keep their rows, the new one starts at 0
            if k in own and k not in fits and base.state_dict()[k].shape[0] < own[k].shape[0]:
                rows = torch.zeros_like(own[k])
                rows[: base.state_dict()[k].shape[0]] = base.state_dict()[k]
                fits[k] = rows
        model.load_state_dict(fits, strict=False)
    if p["freeze_encoder"]:
        model.encoder.requires_grad_(False)
    return model


def train_segmentation(data_dir: Path, out_dir: Path, params: dict | None = None, seed: int = 0) -> dict:
    """Train ``PointSegNet`` on ``data_dir`` (``load_scans`` format), write the weights, return metrics.

    In: ``data_dir`` with ``train/`` and ``val/``; ``out_dir`` for ``segment.pt`` and
    ``pointnet_encoder.pt`` (written atomically; not with ``freeze_encoder``) and ``segment_metrics.json``; ``params`` overriding
    :data:`DEFAULTS` (epochs, lr, batch_size, num_points, voxel_size, widths, ...); ``seed``.
    Out: metrics dict: held-out ``background_iou``, ``gate_iou``, ``drone_iou``, ``miou``, the
    ``ground_removal`` baseline, per-epoch ``train_loss``, counts, params and timings.
    """
    unknown = set(params or {}) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown segmentation params {sorted(unknown)}; known: {sorted(DEFAULTS)}")
    p = {**DEFAULTS, **(params or {})}
    classes = tuple(p["classes"])
    if not 2 <= len(classes) <= len(ALL_CLASSES) or classes != ALL_CLASSES[:len(classes)]:
        raise ValueError(f"classes must be the first 2 to {len(ALL_CLASSES)} of {list(ALL_CLASSES)} (the truth "
                         f"labels' order), got {list(classes)}")
    p["classes"] = classes
    data_dir, out_dir = Path(data_dir), Path(out_dir)
    old_threads = torch.get_num_threads()
    torch.set_num_threads(int(p["threads"]))
    try:
        return _train(data_dir, out_dir, p, int(seed))
    finally:
        torch.set_num_threads(old_threads)


def _train(data_dir: Path, out_dir: Path, p: dict, seed: int) -> dict:
    t0 = time.perf_counter()
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    m, vs = int(p["num_points"]), float(p["voxel_size"])
    repeat = p["drone_repeat"]
    if isinstance(repeat, bool) or not isinstance(repeat, int) or repeat < 1:
        raise ValueError(f"drone_repeat must be an integer >= 1, got {repeat!r}")
    model = _initial_model(p)  # before the data: a bad init file or extra dataset fails at once
    from ..data.scans import read_meta

    for extra in p["extra_train"]:
        try:
            read_meta(extra)
        except FileNotFoundError as err:
            raise FileNotFoundError(f"extra_train: {err}") from None
    classes = p["classes"]
    k = len(classes)
    parts = [prepare_split(_load(d, "train"), m, vs, p["spurious_m"], p["max_train"], num_classes=k)
             for d in [data_dir, *map(Path, p["extra_train"])]]
    xt, mt, yt = (torch.cat(t) for t in zip(*parts))
    xv, mv, yv = prepare_split(_load(data_dir, "val"), m, vs, p["spurious_m"], p["max_val"], num_classes=k)
    t_prep = time.perf_counter() - t0
    yt = torch.where(mt, yt, -1)
    weights = _class_weights(yt, float(p["class_weight_power"]), k)
    opt = torch.optim.Adam([q for q in model.parameters() if q.requires_grad], lr=float(p["lr"]))
    has_drone = (yt == 2).any(dim=1)
    order = torch.cat([torch.arange(len(xt))] + [torch.nonzero(has_drone).squeeze(1)] * (repeat - 1))
    bs, epochs, n = int(p["batch_size"]), int(p["epochs"]), len(order)
    steps = max(1, epochs * math.ceil(n / bs))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=float(p["lr"]), total_steps=steps, pct_start=0.1)
    losses = []
    bar = tqdm(total=steps, desc="segment", unit="batch", dynamic_ncols=True)
    for epoch in range(epochs):
        model.train()
        perm = order[torch.randperm(n, generator=gen)]
        total, count = 0.0, 0
        for i in range(0, n, bs):
            idx = perm[i : i + bs]
            x = _augment(xt[idx], float(p["augment_yaw_deg"]), float(p["augment_tilt_deg"]), gen)
            out = model.outputs(x, mt[idx])
            target = yt[idx].reshape(-1)
            loss = F.cross_entropy(out["logits"].reshape(-1, k), target, weight=weights, ignore_index=-1)
            if out["screen"] is not None:
                loss = loss + _screen_loss(out["screen"].reshape(-1), target, float(p["screen_pos_weight"]))
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            lv = loss.item()
            total, count = total + lv * len(idx), count + len(idx)
            bar.update(1)
            bar.set_postfix(epoch=epoch, loss=f"{lv:.4f}")
        losses.append(total / max(1, count))
    bar.close()
    t_train = time.perf_counter() - t0 - t_prep

    if model.screen_width:
        model.screen_threshold = screen_threshold(model, xt, mt, yt, float(p["screen_recall"]))
    metrics = evaluate(model, xv, mv, yv, classes)
    if model.screen_width:
        metrics["screen"] = screen_stats(model, xv, mv, yv)
    metrics["ground_removal"] = ground_removal_iou(xv, mv, yv)
    metrics.update(
        train_loss=losses,
        train_drone_scans=int(has_drone.sum()),
        class_weights=weights.tolist(),
        n_train=len(xt),
        scans_per_epoch=n,
        n_val=len(xv),
        val_points_per_class={c: int((yv[mv] == i).sum()) for i, c in enumerate(classes)},
        params={k: (list(v) if isinstance(v, tuple) else v) for k, v in p.items()},
        seed=seed,
        prepare_s=round(t_prep, 2),
        train_s=round(t_train, 2),
    )
    model.eval()
    out_dir.mkdir(parents=True, exist_ok=True)
    meta = {"voxel_size": vs, "num_points": m, "subsample": "random", "origin": [0.0, 0.0, 0.0], "seed": seed,
            "classes": list(classes), "gate_iou": metrics["gate_iou"], "drone_iou": metrics["drone_iou"]}
    if "obstacle" in classes:
        meta["obstacle_iou"] = metrics["obstacle_iou"]
    metrics["files"] = [str(save_weights(model, "segment", out_dir / SEGMENT_FILE, meta))]
    if not p["freeze_encoder"]:  # a frozen encoder is the init's: its file (and digest) must stay the one shipped
        metrics["files"].append(str(save_weights(model.encoder, "pointnet_encoder", out_dir / ENCODER_FILE, meta)))
    tmp = out_dir / f".segment_metrics.json.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(metrics, indent=2))
    os.replace(tmp, out_dir / "segment_metrics.json")
    return metrics
