"""``PointNetFeatures``: a frozen PointNet encoder run once per frame, writing a global feature vector."""

from __future__ import annotations

import os

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded

from ._base import CloudTransform
from .pointnet import PointNetEncoder, load_pointnet_encoder


class PointNetFeatures(CloudTransform):
    """Encode a masked cloud into one feature vector with a frozen ``PointNetEncoder``.

    In: ``in_keys = [points (..., M, 3), mask (..., M) bool]`` (default the downsampled cloud and the
    segmentation keep-mask, so background points do not count). Out: ``out_keys = [features (..., F)]``
    (default ``("lidar", "features")``). The encoder runs under ``no_grad`` in eval mode: the policy
    reads the stored features, so PPO never re-runs the encoder over its epochs (the CPU default; a
    fine-tuned encoder belongs inside the policy instead). ``PointNetFeatures.pretrained()`` loads the
    segmentation-trained encoder shipped in ``transforms/weights/``.
    """

    def __init__(
        self,
        encoder: PointNetEncoder | None = None,
        in_keys=(("lidar", "points_ds"), ("lidar", "keep")),
        out_keys=(("lidar", "features"),),
        weights: str | os.PathLike | None = None,
    ):
        in_keys, out_keys = [tuple(k) if isinstance(k, list) else k for k in in_keys], [tuple(k) if isinstance(k, list) else k for k in out_keys]
        if len(in_keys) != 2 or len(out_keys) != 1:
            raise ValueError(f"PointNetFeatures takes in_keys [points, mask] and one out_key, got {in_keys}, {out_keys}")
        if (encoder is None) == (weights is None):  # a random frozen encoder would differ in every process
            raise ValueError("PointNetFeatures needs exactly one of encoder= or weights= (or use .pretrained())")
        super().__init__(in_keys=in_keys, out_keys=out_keys)
        if encoder is None:
            encoder = load_pointnet_encoder(weights)
        if not isinstance(encoder, PointNetEncoder):
            raise ValueError(f"encoder must be a transforms.PointNetEncoder, got {type(encoder).__name__}")
        self.encoder = encoder.eval()
        for p in self.encoder.parameters():
            p.requires_grad_(False)

    @classmethod
    def pretrained(cls, **kwargs) -> "PointNetFeatures":
        return cls(encoder=load_pointnet_encoder(kwargs.pop("weights", None)), **kwargs)

    @property
    def feature_dim(self) -> int:
        return self.encoder.out_dim

    def train(self, mode: bool = True):  # the encoder stays frozen in eval mode
        super().train(mode)
        self.encoder.eval()
        return self

    def _call(self, tensordict: TensorDictBase) -> TensorDictBase:
        points = self._get(tensordict, self.in_keys[0])
        mask = self._get(tensordict, self.in_keys[1])
        with torch.no_grad():
            features = self.encoder.global_features(points, mask)
        tensordict.set(self.out_keys[0], features)
        return tensordict

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        points = self._in_spec(observation_spec, self.in_keys[0])
        shape = (*points.shape[:-2], self.feature_dim)
        observation_spec[self.out_keys[0]] = Unbounded(shape=torch.Size(shape), dtype=torch.float32, device=points.device)
        return observation_spec

    def extra_repr(self) -> str:
        return f"feature_dim={self.feature_dim}"
