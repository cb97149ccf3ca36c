# @package _global_
# Privileged perception for the obstacle tasks: transforms=obstacles with its sectors read from the
# simulator's truth (every ray's noise-free hit and its truth label, class 3 = obstacle) instead of the
# denoised cloud and the segmentation's labels. The chain, the labels it keeps and the features are those
# of obstacles.yaml, so a policy trained with it differs from the preset's only in where the sectors come
# from: it is the bound a perfect obstacle detector would give (docs/obstacles.md). The env writes the truth
# because a stage reads it (EnvFactory); uav-export refuses it (a real drone has no truth).
transforms:
  - {name: VoxelDownsample, voxel_size: 0.15, max_points: 512, subsample: random}
  - {name: ScoreDenoise, pretrained: true}
  - name: PointSegmentation
    pretrained: true
    shipped: segment_obstacles.pt
    keep_classes: [1, 2, 3]
    in_keys: [[lidar, points_dn], [lidar, mask_ds]]
    out_keys: [[lidar, labels], [lidar, keep], [lidar, features]]
  # the labels double as the mask: a truth label is 0 background, 1-3 a class, -1 no hit; only class 3 counts
  - {name: ObstacleSectors, sectors: 9, fov_deg: 90.0, range_m: 15.0, classes: [3],
     in_keys: [[truth, points], [truth, labels], [truth, labels]]}
