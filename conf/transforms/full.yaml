# @package _global_
# The seed paper's chain: downsample -> score-based denoise -> PointNet segmentation (keep gates and
# drones) -> frozen pretrained PointNet features for the policy, once per frame.
transforms:
  - {name: VoxelDownsample, voxel_size: 0.15, max_points: 512, subsample: random}
  - {name: ScoreDenoise, pretrained: true}
  - {name: PointSegmentation, pretrained: true, in_keys: [[lidar, points_dn], [lidar, mask_ds]]}
  - {name: PointNetFeatures, pretrained: true, in_keys: [[lidar, points_dn], [lidar, keep]]}
