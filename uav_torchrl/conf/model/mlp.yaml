# @package model
# State-only actor and critic (no point cloud): the cheap baseline and the ablation.
# Schema and defaults: uav_torchrl/models/config.py (ModelParams).
hidden: [256, 256]
distribution: tanh_normal
use_features: false
feature_dim: 256
feature_scale: 1.0           # features x this before the heads (< 1 damps the first PPO updates on them)
sectors: 0                   # > 0: also read ("lidar", "sectors"), the chain's ObstacleSectors output of this size
sector_frames: 1             # > 1: read the sectors of the last this many scans (the env stacks them: CatFrames)
std: {init: 0.6, step: 0.05, every_frames: 250000, floor: 0.1, learned: false}
