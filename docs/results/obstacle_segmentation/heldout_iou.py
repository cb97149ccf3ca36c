"""Held-out IoU per class and distance bin of a segmentation net on scan datasets (their val splits).

    .venv/bin/python docs/results/obstacle_segmentation/heldout_iou.py WEIGHTS DATASET [DATASET ...]

Prints one JSON object per dataset: the pooled IoU per class and ``iou_by_distance`` (bins of the
downsampled point's range), as ``uav-pretrain task=segment`` reports on its own val split.
"""

import json
import sys
from pathlib import Path

import torch

from transforms import load_segmentation_model
from uav_torchrl.data.scans import load_scans
from uav_torchrl.models.segmentation_training import evaluate, prepare_split


def main(weights: str, datasets: list[str]) -> None:
    torch.set_num_threads(1)
    model = load_segmentation_model(weights)
    classes = tuple(model.meta.get("classes", ("background", "gate", "drone")))
    m, vs = int(model.meta["num_points"]), float(model.meta["voxel_size"])
    for data in datasets:
        points, mask, labels = prepare_split(load_scans(Path(data), "val"), m, vs, num_classes=len(classes))
        result = evaluate(model, points, mask, labels, classes)
        print(json.dumps({"dataset": Path(data).name, "weights": Path(weights).name, "scans": len(points), **result}))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
