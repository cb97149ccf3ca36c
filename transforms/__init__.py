"""Reusable point-cloud transforms for TorchRL (imports torch, tensordict and torchrl only).

Every transform is a ``torchrl.envs.transforms.Transform`` with ``in_keys``/``out_keys`` that runs
on step, reset and ``forward``, keeps fixed shapes with validity masks, works on any leading batch
dims, and declares the specs of the keys it writes. Each has a plain tensor function beneath it.

Pipeline order used by the project: LidarNoise -> VoxelDownsample -> (ScoreDenoise) ->
(PointSegmentation) -> (ObstacleSectors); GroundRemoval writes a mask that can precede or follow downsampling.
``NewScansOnly(*chain)`` runs a chain only where the LiDAR scan is new (a LiDAR slower than the control
loop) and holds its outputs in between.

To add a transform: give it its own module (subclass ``transforms._base.CloudTransform`` to get
reset handling for free), add its names to ``_LAZY`` here. The names load on first use:
``import transforms`` alone imports no torch.
"""

import importlib

# the public names, each -> (module, attribute): a module is imported on first use of one of its names (PEP 562),
# so that `from transforms import NativeLibrary` (the simulator's C build helper) does not import torch
_LAZY = {
    # transforms
    "LidarNoise": ("noise", "LidarNoise"),
    "VoxelDownsample": ("voxel", "VoxelDownsample"),
    "GroundRemoval": ("ground", "GroundRemoval"),
    "PointSegmentation": ("segmentation", "PointSegmentation"),
    "ScoreDenoise": ("denoise", "ScoreDenoise"),
    "PointNetFeatures": ("features", "PointNetFeatures"),
    "ObstacleSectors": ("sectors", "ObstacleSectors"),
    "NewScansOnly": ("new_scans", "NewScansOnly"),
    # networks
    "ScoreDenoiseNet": ("denoise", "ScoreDenoiseNet"),
    "PointNetEncoder": ("pointnet", "PointNetEncoder"),
    "load_pointnet_encoder": ("pointnet", "load_pointnet_encoder"),
    # tensor functions
    "lidar_noise": ("noise", "lidar_noise"),
    "lidar_range_noise": ("noise", "lidar_range_noise"),
    "voxel_downsample": ("voxel", "voxel_downsample"),
    "voxel_downsample_exportable": ("voxel", "voxel_downsample_exportable"),
    "ransac_ground_mask": ("ground", "ransac_ground_mask"),
    "segment_points": ("segmentation", "segment_points"),
    "score_denoise": ("denoise", "score_denoise"),
    "knn_graph": ("knn", "knn_graph"),
    "masked_max_pool": ("pointnet", "masked_max_pool"),
    "obstacle_sectors": ("sectors", "obstacle_sectors"),
    # the networks' weights files (one format) and the shipped ones
    "save_weights": ("weights_file", "save_weights"),
    "load_weights": ("weights_file", "load_weights"),
    "load_segmentation_model": ("segmentation", "load_segmentation_model"),
    "PointSegNet": ("segnet", "PointSegNet"),
    "SEGMENT_CLASSES": ("segmentation", "CLASSES"),
    "OBSTACLE_CLASS": ("sectors", "OBSTACLE_CLASS"),
    "WEIGHTS_DIR": ("pointnet", "WEIGHTS_DIR"),
    "DENOISE_WEIGHTS": ("denoise", "WEIGHTS_PATH"),
    "ENCODER_FILE": ("pointnet", "ENCODER_FILE"),
    "SEGMENT_FILE": ("segmentation", "SEGMENT_FILE"),
    # the compiled loops (built on first use; the numpy/torch paths give the same results without them)
    "NativeLibrary": ("_build", "NativeLibrary"),
    "kernels_status": ("_native", "status"),
    "kernels_switched_off": ("_native", "switched_off"),
}
__all__ = list(_LAZY)


def __getattr__(name: str):
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'transforms' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(f".{module}", __name__), attr)
    globals()[name] = value
    return value


def __dir__() -> list:
    return sorted(set(globals()) | set(__all__))
