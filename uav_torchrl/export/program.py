"""A checkpoint's deterministic policy and its observation chain as one ``nn.Module`` that ``torch.export`` traces.

``PolicyProgram`` goes from what the drone has (one LiDAR scan and the flight-state vector) to the action:
the chain's stages (voxel -> denoise -> segmentation -> features, as the policy was trained with them)
through their fixed-shape torch paths (``export/ops.py``), then the actor's heads and its deterministic
action. ``LidarNoise`` is left out: it simulates the sensor's noise in training, and a real sensor brings its
own. Built by :func:`policy_program` from the same transform objects the env runs, so the weights are theirs.
"""

from __future__ import annotations

import torch
from torch import nn

from transforms import (LidarNoise, ObstacleSectors, PointNetFeatures, PointSegmentation, ScoreDenoise,
                        VoxelDownsample, obstacle_sectors, voxel_downsample_exportable)

from ..models.config import FEATURES_KEY, ModelParams
from ..models.encoder import _Encode, policy_pipeline
from ..models.policy import GaussianHead, gaussian_head
from ..params import build
from .ops import encode_fixed, segment_fixed

POINTS_KEY, MASK_KEY = ("lidar", "points"), ("lidar", "mask")
Key = tuple[str, ...]


class _Voxel(nn.Module):
    def __init__(self, t: VoxelDownsample):
        super().__init__()
        if t.subsample != "random":
            raise ValueError(f"VoxelDownsample(subsample={t.subsample!r}) cannot be exported (its farthest-point "
                             "loop has a data-dependent start); export supports subsample='random'")
        self.keys = (tuple(t.in_keys), tuple(t.out_keys))
        self.args = (t.voxel_size, t.max_points, tuple(t.origin or (0.0, 0.0, 0.0)), t.seed)
        if t.origin is None:
            raise ValueError("VoxelDownsample(origin=None) cannot be exported; export supports a fixed origin")

    def forward(self, values: dict) -> None:
        (points, mask), outs = [values[k] for k in self.keys[0]], self.keys[1]
        pts, msk = voxel_downsample_exportable(points[0], mask[0], *self.args)
        values[outs[0]], values[outs[1]] = pts[None], msk[None]


class _Denoise(nn.Module):
    def __init__(self, t: ScoreDenoise):
        super().__init__()
        self.keys = (tuple(t.in_keys), tuple(t.out_keys))
        self.model, self.args = t.model, (t.steps, t.step_size, t.decay)

    def forward(self, values: dict) -> None:
        points, mask = [values[k] for k in self.keys[0]]
        clean = torch.where(mask.unsqueeze(-1), points, 0.0)
        # forward, not the fused denoise(): its cache of fused weights keys on data pointers, which traced tensors lack
        out = self.model(clean, mask, *self.args) if self.args[0] else clean
        values[self.keys[1][0]] = torch.where(mask.unsqueeze(-1), out, points)


class _Segment(nn.Module):
    def __init__(self, t: PointSegmentation, compact: bool):
        super().__init__()
        self.keys = (tuple(t.in_keys), tuple(t.out_keys))
        self.model, self.compact = t.model, compact
        keep_lookup = torch.zeros(t.model.num_classes, dtype=torch.bool)  # "is this class kept", by class id
        keep_lookup[list(t.keep_classes)] = True
        self.register_buffer("keep_lookup", keep_lookup)

    def forward(self, values: dict) -> None:
        points, mask = [values[k] for k in self.keys[0]]
        outs = segment_fixed(self.model, points, mask, self.keep_lookup, len(self.keys[1]) > 2, self.compact)
        values.update(zip(self.keys[1], outs))


class _Features(nn.Module):
    def __init__(self, encoder: nn.Module, in_keys, out_key: Key):
        super().__init__()
        self.keys = (tuple(tuple(k) for k in in_keys), tuple(out_key))
        self.encoder = encoder

    def forward(self, values: dict) -> None:
        points, mask = [values[k] for k in self.keys[0]]
        values[self.keys[1]] = encode_fixed(self.encoder, points, mask)


class _Sectors(nn.Module):
    def __init__(self, t: ObstacleSectors):
        super().__init__()
        self.keys = (tuple(tuple(k) for k in t.in_keys), tuple(t.out_keys[0]))
        self.args = (t.classes, t.sectors, t.fov_deg, t.range_m)

    def forward(self, values: dict) -> None:
        points, labels, mask = [values[k] for k in self.keys[0]]
        values[self.keys[1]] = obstacle_sectors(points, labels, mask, *self.args)


def _stage(t, compact: bool) -> nn.Module | None:
    from ..envs.pipeline import is_memory, is_truth_key  # lazily: uav_torchrl.envs loads pybullet

    if isinstance(t, LidarNoise):
        return None
    if isinstance(t, VoxelDownsample):
        return _Voxel(t)
    if isinstance(t, ScoreDenoise):
        return _Denoise(t)
    if isinstance(t, PointSegmentation):
        return _Segment(t, compact)
    if isinstance(t, PointNetFeatures):
        return _Features(t.encoder, t.in_keys, t.out_keys[0])
    if isinstance(t, ObstacleSectors):
        if any(is_truth_key(k) for k in t.in_keys):
            raise ValueError(f"ObstacleSectors reads the simulator's truth ({list(t.in_keys)}: "
                             "transforms=obstacles_truth): a drone has none; export a policy trained on its own cloud")
        return _Sectors(t)
    if is_memory(t):
        raise ValueError("model.sector_frames > 1 stacks the sectors of the last scans (CatFrames): an exported "
                         "program takes one scan and keeps no memory; export a policy with model.sector_frames=1")
    raise ValueError(f"{type(t).__name__} has no exportable path; exportable: VoxelDownsample, ScoreDenoise, "
                     "PointSegmentation, PointNetFeatures, ObstacleSectors (LidarNoise is left out)")


class PolicyProgram(nn.Module):
    """The deterministic policy of a checkpoint with its observation chain, in torch ops only.

    In: ``points`` (R, 3) float32 and ``mask`` (R,) bool, one LiDAR scan in the body frame in ray order
    (zeros and ``False`` where a ray returned nothing), and ``state`` (S,) float32, the flight-state vector;
    a state-only policy takes ``state`` alone (``uses_lidar`` is False). Out: ``action`` (4,) float32 in
    [-1, 1], what the env applies (the tanh of the mean, or the mean clipped for a ``normal`` policy).
    """

    def __init__(self, stages: list[nn.Module], head: GaussianHead, lidar_keys: list, distribution: str):
        super().__init__()
        self.stages = nn.ModuleList(stages)
        self.head = head
        self.lidar_keys = [tuple(k) for k in lidar_keys]  # what the heads read beside the state, in order
        self.tanh = distribution == "tanh_normal"

    @property
    def uses_lidar(self) -> bool:
        return bool(self.lidar_keys)

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        if self.lidar_keys:
            points, mask, state = inputs
            values = {POINTS_KEY: points[None], MASK_KEY: mask[None]}
            for stage in self.stages:
                stage(values)
            loc = self.head.head(state[None], *[values[k] for k in self.lidar_keys])
        else:
            (state,) = inputs
            loc = self.head.head(state[None])
        return (torch.tanh(loc) if self.tanh else loc.clamp(-1.0, 1.0))[0]


def policy_program(actor, train_config: dict, compact: bool = True) -> PolicyProgram:
    """The ``PolicyProgram`` of a trained ``actor`` and the run config it was trained with (eval mode);
    ``compact=False``: segmentation without data-dependent sizes (``ops.segment_fixed``), for AOTInductor."""
    from ..envs.pipeline import build_pipeline  # lazily: uav_torchrl.envs loads pybullet

    model = build(ModelParams, train_config["model"], "model")
    chain = build_pipeline(policy_pipeline(train_config.get("transforms"), model))
    stages = [s for s in (_stage(t, compact) for t in chain) if s is not None]
    trained = [m for m in actor.modules() if isinstance(m, _Encode)]  # freeze=false: the encoder is the actor's
    if model.use_features and trained:
        stages.append(_Features(trained[0].encoder, model.encoder.keys, FEATURES_KEY))
    return PolicyProgram(stages, gaussian_head(actor), model.input_keys[1:], model.distribution).eval()


def example_inputs(program: PolicyProgram, num_rays: int, state_dim: int) -> tuple[torch.Tensor, ...]:
    """Zero inputs of the program's shapes (what ``torch.export`` traces with; shapes are static)."""
    state = torch.zeros(state_dim)
    if not program.uses_lidar:
        return (state,)
    return torch.zeros(num_rays, 3), torch.zeros(num_rays, dtype=torch.bool), state
