"""Per-point semantic segmentation (background / gate / drone) of downsampled clouds with a PointNet."""

from __future__ import annotations

import functools
import math
import os
from pathlib import Path
from collections.abc import Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded

from ._base import CloudTransform, cloud_batch_shape, mask_spec
from ._checks import check_cloud, check_keys
from .pointnet import WEIGHTS_DIR
from .weights_file import load_weights
from .segnet import PointSegNet

__all__ = ["PointSegmentation", "segment_points", "load_segmentation_model", "CLASSES"]

CLASSES = ("background", "gate", "drone")
SEGMENT_FILE = "segment.pt"


def load_segmentation_model(path: str | os.PathLike | None = None) -> PointSegNet:
    """A ``PointSegNet`` (eval mode) from ``path``, by default ``transforms/weights/segment.pt``.

    ``model.meta`` holds the file's metadata: the preprocessing it was trained with (``voxel_size``,
    ``num_points``, ``subsample``) and its held-out IoUs.
    """
    blob = load_weights(WEIGHTS_DIR / SEGMENT_FILE if path is None else path, "segment")
    model = PointSegNet.from_config(blob["config"])
    model.load_state_dict(blob["state_dict"])
    model.meta = dict(blob.get("meta", {}))
    return model.eval()


def _class_ids(keep_classes: Sequence[int], num_classes: int) -> tuple[int, ...]:
    """The sorted, distinct class ids of ``keep_classes``; ``ValueError`` unless each is in [0, num_classes)."""
    try:
        classes = tuple(sorted({int(c) for c in keep_classes}))
    except (TypeError, ValueError):
        raise ValueError(f"keep_classes must be a sequence of class ids, got {keep_classes!r}") from None
    if any(not 0 <= c < num_classes for c in classes):
        raise ValueError(f"keep_classes must be class ids in [0, {num_classes}), got {keep_classes!r}")
    return classes


def _keep_lookup(keep_classes: Sequence[int], num_classes: int, device=None) -> torch.Tensor:
    """The (num_classes,) bool table "is this class kept", built once per setting (do not modify it)."""
    return _cached_lookup(_class_ids(keep_classes, num_classes), num_classes, device)


@functools.lru_cache(maxsize=64)
def _cached_lookup(classes: tuple[int, ...], num_classes: int, device) -> torch.Tensor:
    lut = torch.zeros(num_classes, dtype=torch.bool)
    lut[list(classes)] = True
    return lut.to(device)


def segment_points(
    points: torch.Tensor,
    mask: torch.Tensor | None,
    model: PointSegNet,
    keep_classes: Sequence[int] = (1, 2),
    return_features: bool = False,
):
    """Label every point of fixed-size clouds with ``model`` (no gradients).

    Args:
        points: (..., M, 3) float; any leading batch dims. Valid points must be finite.
        mask: (..., M) bool validity (integer 0/1 accepted), or ``None`` for all valid.
        model: a ``PointSegNet`` (see :func:`load_segmentation_model`).
        keep_classes: classes whose points the keep-mask keeps (default gate and drone).
        return_features: also return the (..., F) max pool of the encoder's last layer over the
            KEPT points (zeros when none is kept): the per-frame PointNet feature for a policy (with a
            ``global_layer`` before the last, only the kept points run the encoder's last layers).

    Returns:
        ``(labels, keep)`` or ``(labels, keep, features)``: ``labels`` (..., M) int64, the argmax class
        (0 background, 1 gate, 2 drone), 0 at invalid points; ``keep`` (..., M) bool, valid points
        whose label is in ``keep_classes``.
    """
    if not isinstance(model, PointSegNet):
        raise ValueError(f"model must be a transforms.segnet.PointSegNet, got {type(model).__name__}")
    mask = check_cloud(points, mask)
    batch, m = points.shape[:-2], points.shape[-2]
    b = math.prod(batch)
    param = next(model.parameters())
    pts = points.reshape(b, m, 3).to(param.dtype)
    msk = mask.reshape(b, m)
    lut = _keep_lookup(keep_classes, model.num_classes, points.device)
    with torch.no_grad():
        if b != 1 and model.encoder.tnet is None:  # a batch: all clouds' valid points in one pass
            labels, deep, cloud = model.predict_compact(pts, msk)
            keep = lut[labels] & msk
            if return_features:
                feats = model.kept_features_compact(deep, cloud, keep.reshape(-1)[msk.reshape(-1)], b)
                return labels.reshape(*batch, m), keep.reshape(*batch, m), feats.reshape(*batch, -1).to(points.dtype)
            return labels.reshape(*batch, m), keep.reshape(*batch, m)
        if b != 1:
            labels, deep = model.predict(pts, msk)
            keep = lut[labels] & msk
            kept = keep
        else:  # one cloud (an env step): its valid points only, indexed in numpy (a fraction of torch's per-op cost)
            dev = points.device
            valid = np.flatnonzero(msk[0].cpu().numpy())
            labels, keep = np.zeros((1, m), dtype=np.int64), np.zeros((1, m), dtype=bool)
            if valid.size == 0:  # a scan that saw nothing
                deep = pts.new_zeros(1, 0, model.encoder.widths[model.global_layer])
                kept = torch.zeros(1, 0, dtype=torch.bool, device=dev)
            else:
                sub_labels, deep = model.predict_cloud(pts if valid.size == m else pts[:, torch.from_numpy(valid).to(dev)])
                kept = lut[sub_labels]
                labels[:, valid], keep[:, valid] = sub_labels.cpu().numpy(), kept.cpu().numpy()
            labels, keep = torch.from_numpy(labels).to(dev), torch.from_numpy(keep).to(dev)
        out = (labels.reshape(*batch, m), keep.reshape(*batch, m))
        if return_features:
            feats = model.kept_features(deep, kept)
            out = (*out, feats.reshape(*batch, -1).to(points.dtype))
    return out


class PointSegmentation(CloudTransform):
    """Label each downsampled point background / gate / drone with a PointNet (TorchRL transform).

    In: ``in_keys = [points, mask]``, default ``[("lidar", "points_ds"), ("lidar", "mask_ds")]``, of shapes
    (..., M, 3) float and (..., M) bool (VoxelDownsample's outputs; any leading batch dims).
    Out: ``out_keys = [labels, keep]`` or ``[labels, keep, features]``, default
    ``[("lidar", "labels"), ("lidar", "keep")]``: ``labels`` (..., M) int64 (0 background, 1 gate,
    2 drone; invalid points get 0), ``keep`` (..., M) bool (valid points whose label is in
    ``keep_classes``, default gate and drone: the background is dropped) and, when a third key is
    given (e.g. ``("lidar", "features")``), the (..., F) max pool of the PointNet encoder's last layer
    over the kept points (zeros when none). Specs: ``Categorical(3)``, bool ``Binary`` and
    ``Unbounded`` with the parent's batch dims. Runs on step, reset and ``forward``, under no_grad.

    The shipped net is a PointNet (per-point features ++ global max-pooled feature -> per-point MLP)
    with local-shape features and a cheap screen head that sends only the likely gate/drone points
    (~40 of ~470 a scan) through the full head (see ``PointSegNet``); about 2 ms per scan on one CPU
    thread, features included.
    Build it from a ``model`` (``PointSegNet``), a ``weights`` file, or ``PointSegmentation.pretrained()``
    (``transforms/weights/segment.pt``). Missing weights, bad shapes and non-finite valid points raise
    ``ValueError``.
    """

    def __init__(self, model: PointSegNet | None = None, weights: str | os.PathLike | None = None,
                 in_keys=None, out_keys=None, keep_classes: Sequence[int] = (1, 2)):
        if (model is None) == (weights is None):
            raise ValueError("PointSegmentation needs exactly one of model= or weights= (or use .pretrained())")
        if model is None:
            model = load_segmentation_model(weights)
        if not isinstance(model, PointSegNet):
            raise ValueError(f"model must be a transforms.segnet.PointSegNet, got {type(model).__name__}")
        self.keep_classes = _class_ids(keep_classes, model.num_classes)
        if in_keys is None:
            in_keys = [("lidar", "points_ds"), ("lidar", "mask_ds")]
        if out_keys is None:
            out_keys = [("lidar", "labels"), ("lidar", "keep")]
        in_keys = check_keys("in_keys", in_keys, 2)
        out_keys = check_keys("out_keys", out_keys, (2, 3))
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        self.model = model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)

    @classmethod
    def pretrained(cls, shipped: str = SEGMENT_FILE, **kwargs) -> "PointSegmentation":
        """The transform with shipped weights: ``transforms/weights/segment.pt`` (background, gate, drone), or
        another file there named by ``shipped`` (``segment_obstacles.pt`` adds the obstacle class: keep it
        with ``keep_classes=(1, 2, 3)``)."""
        path = WEIGHTS_DIR / str(shipped)
        if Path(str(shipped)).name != str(shipped) or not path.is_file():
            have = sorted(p.name for p in WEIGHTS_DIR.glob("segment*.pt"))
            raise ValueError(f"shipped={shipped!r} is not a segmentation weights file in transforms/weights; have {have}")
        return cls(weights=path, **kwargs)

    def train(self, mode: bool = True):  # the network stays in eval mode (frozen)
        super().train(mode)
        self.model.eval()
        return self

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        points = self._get(tensordict, self.in_keys[0])
        if points is None:
            return tensordict
        mask = self._get(tensordict, self.in_keys[1])
        want = len(self.out_keys) > 2
        out = segment_points(points, mask, self.model, self.keep_classes, return_features=want)
        for key, value in zip(self.out_keys, out):
            tensordict.set(key, value)
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = self._in_spec(observation_spec, self.in_keys[0])
        batch = cloud_batch_shape(spec, self.in_keys[0], type(self).__name__)
        shape = spec.shape[:-1]
        observation_spec[self.out_keys[0]] = Categorical(
            self.model.num_classes, shape=shape, dtype=torch.int64, device=spec.device
        )
        observation_spec[self.out_keys[1]] = mask_spec(shape, spec.device)
        if len(self.out_keys) > 2:
            f = self.model.encoder.out_dim
            observation_spec[self.out_keys[2]] = Unbounded(shape=(*batch, f), dtype=spec.dtype, device=spec.device)
        return observation_spec

    def extra_repr(self) -> str:
        enc = self.model.encoder
        return f"widths={enc.widths}, head_widths={self.model.head_widths}, keep_classes={self.keep_classes}"
