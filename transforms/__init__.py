"""Reusable point-cloud transforms for TorchRL (imports torch, tensordict and torchrl only).

Every transform is a ``torchrl.envs.transforms.Transform`` with ``in_keys``/``out_keys`` that runs
on step, reset and ``forward``, keeps fixed shapes with validity masks, works on any leading batch
dims, and declares the specs of the keys it writes. Each has a plain tensor function beneath it.

Pipeline order used by the project: LidarNoise -> VoxelDownsample -> (ScoreDenoise) ->
(PointSegmentation) -> (ObstacleSectors); GroundRemoval writes a mask that can precede or follow downsampling.
``NewScansOnly(*chain)`` runs a chain only where the LiDAR scan is new (a LiDAR slower than the control
loop) and holds its outputs in between.

To add a transform: give it its own module (subclass ``transforms._base.CloudTransform`` to get
reset handling for free), import it here and list its names in ``__all__``.
"""

from ._native import NativeLibrary
from ._native import status as kernels_status
from ._native import switched_off as kernels_switched_off
from .denoise import WEIGHTS_PATH as DENOISE_WEIGHTS
from .denoise import ScoreDenoise, ScoreDenoiseNet, score_denoise
from .features import PointNetFeatures
from .ground import GroundRemoval, ransac_ground_mask
from .new_scans import NewScansOnly
from .noise import LidarNoise, lidar_noise, lidar_range_noise
from .knn import knn_graph
from .pointnet import ENCODER_FILE, WEIGHTS_DIR, PointNetEncoder, load_pointnet_encoder, masked_max_pool
from .segmentation import CLASSES as SEGMENT_CLASSES
from .segmentation import SEGMENT_FILE, PointSegmentation, load_segmentation_model, segment_points
from .sectors import OBSTACLE_CLASS, ObstacleSectors, obstacle_sectors
from .segnet import PointSegNet
from .voxel import VoxelDownsample, voxel_downsample, voxel_downsample_exportable
from .weights_file import load_weights, save_weights

__all__ = [
    # transforms
    "LidarNoise",
    "VoxelDownsample",
    "GroundRemoval",
    "PointSegmentation",
    "ScoreDenoise",
    "PointNetFeatures",
    "ObstacleSectors",
    "NewScansOnly",
    # networks
    "ScoreDenoiseNet",
    "PointNetEncoder",
    "load_pointnet_encoder",
    # tensor functions
    "lidar_noise",
    "lidar_range_noise",
    "voxel_downsample",
    "voxel_downsample_exportable",
    "ransac_ground_mask",
    "segment_points",
    "score_denoise",
    "knn_graph",
    "masked_max_pool",
    "obstacle_sectors",
    # the networks' weights files (one format) and the shipped ones
    "save_weights",
    "load_weights",
    "load_segmentation_model",
    "PointSegNet",
    "SEGMENT_CLASSES",
    "OBSTACLE_CLASS",
    "WEIGHTS_DIR",
    "DENOISE_WEIGHTS",
    "ENCODER_FILE",
    "SEGMENT_FILE",
    # the compiled loops (built on first use; the numpy/torch paths give the same results without them)
    "NativeLibrary",
    "kernels_status",
    "kernels_switched_off",
]
