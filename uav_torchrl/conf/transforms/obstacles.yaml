# @package _global_
# The full chain for the obstacle tasks (obstacles=static|dynamic|mixed): the same as full.yaml, with the
# segmentation net that also knows obstacles (transforms/weights/segment_obstacles.pt: the shipped net's
# frozen encoder, its head trained again with a fourth class on obstacle scans, docs/obstacles.md), keeping
# gates, drones and obstacles. The encoder, hence the features' meaning, is the shipped one. Last, ObstacleSectors.
transforms:
  - {name: VoxelDownsample, voxel_size: 0.15, max_points: 512, subsample: random}
  - {name: ScoreDenoise, pretrained: true}
  - name: PointSegmentation
    pretrained: true
    shipped: segment_obstacles.pt
    keep_classes: [1, 2, 3]
    in_keys: [[lidar, points_dn], [lidar, mask_ds]]
    out_keys: [[lidar, labels], [lidar, keep], [lidar, features]]
  # the nearest obstacle-class point per 10-deg bearing sector of the LiDAR's 90-deg field of view (lidar=vlp16_front), an input the
  # policy reads beside the state with model.sectors=9 (experiment=obstacles); policies without it ignore it
  - {name: ObstacleSectors, sectors: 9, fov_deg: 90.0, range_m: 15.0, classes: [3]}
