"""Where the policy's PointNet features come from: a frozen encoder in the env, or a trained one in the policy.

``model.encoder.freeze=true`` (the CPU default): the encoder runs once per frame as a TorchRL transform at
the end of the env's transform chain and writes ``("lidar", "features")``; the collector stores them and
PPO's epochs and GAE only run the small heads. ``freeze=false``: the encoder is a module of the actor and
of the critic (one copy each, or one shared with ``shared=true``), reads the points and mask of the chain
and is trained end to end by PPO; GAE and every epoch re-run it (the cost is in BENCHMARKS.md).
"""

from __future__ import annotations

import copy

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from transforms import ENCODER_FILE, PointNetEncoder, load_pointnet_encoder, masked_max_pool

from .config import FEATURES_KEY, SHIPPED, EncoderParams

__all__ = ["build_encoder", "policy_pipeline", "encoder_modules", "trains_encoder"]


def build_encoder(params: EncoderParams) -> PointNetEncoder:
    """The encoder: the shipped or given pretrained weights, or a fresh one of ``widths``."""
    if params.pretrained is None:
        return PointNetEncoder(widths=tuple(params.widths))
    return load_pointnet_encoder(None if params.pretrained == SHIPPED else params.pretrained)


def _writes_features(chain: list[dict]) -> bool:
    for entry in chain:
        out_keys = entry.get("out_keys")
        if out_keys is None and entry.get("name") == "PointNetFeatures":  # its default out key
            return True
        if any(list(k) == list(FEATURES_KEY) for k in out_keys or [] if isinstance(k, (list, tuple))):
            return True
    return False


def policy_pipeline(chain: list[dict] | None, model) -> list[dict]:
    """The env's transform chain for a policy with ``model`` (``ModelParams``): ``chain`` plus, for a frozen
    encoder, the ``PointNetFeatures`` stage that writes ``("lidar", "features")``, and last, for
    ``model.sector_frames > 1``, TorchRL's ``CatFrames`` stacking the last scans' ``("lidar", "sectors")``.

    A chain that already writes the features (``PointSegmentation`` with a third out key: the shipped
    segmentation net's encoder IS the shipped encoder, so one pass gives labels and features) keeps them
    when the encoder is the shipped one; any other encoder file gets its own stage.
    """
    chain = list(chain or [])
    memory = [{"name": "CatFrames", "N": model.sector_frames, "dim": -1, "in_keys": [["lidar", "sectors"]]}
              ] if model.sector_frames > 1 else []
    if not model.use_features or not model.encoder.freeze:
        return chain + memory
    enc = model.encoder
    if enc.pretrained == SHIPPED and _writes_features(chain):
        return chain + memory
    stage = {"name": "PointNetFeatures", "in_keys": [list(k) for k in enc.keys], "out_keys": [list(FEATURES_KEY)]}
    if enc.pretrained == SHIPPED:
        stage["pretrained"] = True  # PointNetFeatures.pretrained(): transforms/weights/pointnet_encoder.pt
    else:
        stage["weights"] = enc.pretrained
    return chain + [stage] + memory


def weights_read(pipeline: list[dict], model) -> set[str]:
    """The ``transforms/weights`` files a run with this env ``pipeline`` and ``model`` reads: its chain's
    pretrained stages, and the shipped encoder when the policy builds one (none for a state-only run)."""
    from ..envs.pipeline import shipped_weights_read  # lazily: uav_torchrl.envs loads pybullet

    files = shipped_weights_read(pipeline)
    if model.use_features and model.encoder.pretrained == SHIPPED:
        files.add(ENCODER_FILE)
    return files


class _Encode(nn.Module):
    def __init__(self, encoder: PointNetEncoder):
        super().__init__()
        self.encoder = encoder

    def forward(self, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        # unchecked (the env's transforms already checked these clouds). Only the masked points run the
        # encoder: a segmentation keep-mask holds ~5% of a scan, so PPO's passes cost ~1/20 of the padded
        # cloud's. The point count is data-dependent, so GAE must not vmap over it (ppo.py sets
        # deactivate_vmap); a T-Net mixes the points, so it takes the padded pass.
        batch, n = points.shape[:-2], points.shape[-2]
        pts, msk = points.reshape(-1, n, points.shape[-1]), mask.reshape(-1, n).bool()
        if self.encoder.tnet is None:
            return self.encoder.compact_global(pts, msk).reshape(*batch, -1)
        _, last = self.encoder.point_features(pts, msk)
        return masked_max_pool(last, msk).reshape(*batch, -1)


def trains_encoder(model) -> bool:
    """Whether the policy of ``model`` (``ModelParams``) holds an encoder that PPO trains: its
    GAE must then run the critic without vmap (``GAE(..., deactivate_vmap=True)``, see ``_Encode``)."""
    return bool(model.use_features and not model.encoder.freeze)


def encoder_modules(params: EncoderParams) -> tuple[TensorDictModule, TensorDictModule]:
    """(actor's, critic's) trainable encoder modules ``points, mask -> ("lidar", "features")`` (freeze=false).

    ``shared=true`` returns the same module twice.
    """
    encoder = build_encoder(params).train()
    for p in encoder.parameters():
        p.requires_grad_(True)
    actor_enc = TensorDictModule(_Encode(encoder), in_keys=params.keys, out_keys=[FEATURES_KEY])
    if params.shared:
        return actor_enc, actor_enc
    critic_enc = TensorDictModule(_Encode(copy.deepcopy(encoder)), in_keys=params.keys, out_keys=[FEATURES_KEY])
    return actor_enc, critic_enc
