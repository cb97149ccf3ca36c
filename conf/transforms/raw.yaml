# @package _global_
# PointNet on the raw (downsampled) cloud: no denoising, no segmentation (an ablation).
transforms:
  - {name: VoxelDownsample, voxel_size: 0.15, max_points: 512, subsample: random}
  - {name: PointNetFeatures, pretrained: true, in_keys: [[lidar, points_ds], [lidar, mask_ds]]}
