"""Segmentation quality and cost: held-out per-class IoU and time per scan (one thread) of
``PointSegmentation`` (PointNet) and of the ``GroundRemoval`` baseline (non-ground = "gate or drone")."""

from __future__ import annotations

import statistics
import time
from pathlib import Path
from typing import Callable

import torch

from transforms import SEGMENT_CLASSES, load_segmentation_model, ransac_ground_mask, segment_points

from ..models.segmentation_training import (
    _load,
    confusion,
    ground_removal_iou,
    iou_from_confusion,
    predict,
    prepare_split,
)

__all__ = ["segmentation_table", "format_table"]


def _ms_per_scan(fn: Callable[[], object], repeats: int) -> float:
    for _ in range(3):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def segmentation_table(data_dir, weights=None, split: str = "val", max_scans: int | None = None,
                       repeats: int = 50, distance_threshold: float = 0.1) -> list[dict]:
    """Rows ``{name, background_iou, gate_iou, drone_iou, object_iou, ms_per_scan, ...}`` on ``split``.

    In: ``data_dir`` a ``load_scans`` dataset; ``weights`` a ``segment.pt`` (default: the shipped one).
    Scans are preprocessed as in training, with the voxel size and point count stored in the weights.
    ``object_iou`` is the IoU of "gate or drone" vs background, the only thing GroundRemoval can tell
    (its gate/drone IoUs are ``None``). ``ms_per_scan`` is the median time of one call on one
    downsampled scan, with ``torch.set_num_threads(1)``.
    """
    model = load_segmentation_model(weights)
    meta = model.meta
    vs, m = float(meta.get("voxel_size", 0.15)), int(meta.get("num_points", 512))
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        pts, msk, lab = prepare_split(_load(Path(data_dir), split), m, vs, limit=max_scans)
        pred = predict(model, pts, msk)
        target = torch.where(msk, lab, -1)
        ious = iou_from_confusion(confusion(pred, target))
        obj = iou_from_confusion(confusion((pred > 0).long(), torch.where(target >= 0, (target > 0).long(), -1), 2))
        one_p, one_m = pts[0], msk[0]
        seg_ms = _ms_per_scan(lambda: segment_points(one_p, one_m, model), repeats)
        gr = ground_removal_iou(pts, msk, lab, distance_threshold)
        gr_ms = _ms_per_scan(lambda: ransac_ground_mask(one_p, one_m, distance_threshold, up=(0.0, 0.0, 1.0)), repeats)
    finally:
        torch.set_num_threads(old)
    common = {"scans": len(pts), "points_per_scan": m, "voxel_size": vs, "split": split}
    seg_row = {"name": "PointSegmentation", **{f"{c}_iou": v for c, v in zip(SEGMENT_CLASSES, ious)},
               "object_iou": obj[1], "ms_per_scan": seg_ms, **common}
    gr_row = {"name": "GroundRemoval", "background_iou": gr["background_iou"], "gate_iou": None,
              "drone_iou": None, "object_iou": gr["object_iou"], "ms_per_scan": gr_ms, **common}
    return [seg_row, gr_row]


def format_table(rows: list[dict]) -> str:
    cols = ("background_iou", "gate_iou", "drone_iou", "object_iou", "ms_per_scan")
    lines = [f"{'name':<18}" + "".join(f"{c:>16}" for c in cols)]
    for r in rows:
        cells = "".join(f"{'-':>16}" if r[c] is None else f"{r[c]:>16.3f}" for c in cols)
        lines.append(f"{r['name']:<18}{cells}")
    return "\n".join(lines)


if __name__ == "__main__":  # python -m uav_torchrl.bench.segmentation_quality DATA_DIR [WEIGHTS]
    import sys

    print(format_table(segmentation_table(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else None)))
