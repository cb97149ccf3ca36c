# @package model
# Heads over the state and the PointNet features ("lidar", "features"). With encoder.freeze=true the
# pretrained encoder runs once per frame in the env (the features of the full chain's segmentation
# pass, or a PointNetFeatures stage); freeze=false puts it inside the actor and critic and PPO trains it
# end to end on each frame's kept points (3x slower PPO updates than frozen on this CPU: BENCHMARKS.md).
# See uav_torchrl/models/encoder.py.
defaults:
  - mlp
  - _self_
use_features: true
encoder:
  pretrained: shipped        # shipped (transforms/weights/pointnet_encoder.pt) | a weights file | null (random init)
  freeze: true
  shared: false              # freeze=false: one encoder for actor and critic
  widths: [64, 128, 256]     # pretrained=null only
  # points_key / mask_key (what the encoder reads) default to the full chain's [lidar, points_dn] and
  # [lidar, keep]; each transforms/*.yaml sets its own (composed before this group, so not set here)
