# @package _global_
# PointNet on the raw (downsampled) cloud: no denoising, no segmentation (an ablation). The policy's
# encoder reads the downsampled points (frozen: a PointNetFeatures stage is added; see models/encoder.py).
transforms:
  - {name: VoxelDownsample, voxel_size: 0.15, max_points: 512, subsample: random}
model:
  encoder:
    points_key: [lidar, points_ds]
    mask_key: [lidar, mask_ds]
