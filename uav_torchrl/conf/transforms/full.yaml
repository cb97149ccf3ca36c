# @package _global_
# The seed paper's chain: downsample -> score-based denoise -> PointNet segmentation (keep gates and
# drones). The segmentation net's encoder is the pretrained PointNet: its last layer, max-pooled over
# the kept points, is the policy's feature vector ("lidar", "features"), so one encoder pass per frame
# gives both the labels and the features (PointNetFeatures would run the same encoder a second time).
transforms:
  - {name: VoxelDownsample, voxel_size: 0.15, max_points: 512, subsample: random}
  - {name: ScoreDenoise, pretrained: true}
  - name: PointSegmentation
    pretrained: true
    in_keys: [[lidar, points_dn], [lidar, mask_ds]]
    out_keys: [[lidar, labels], [lidar, keep], [lidar, features]]
