# @package model
# Heads over the state and the frozen pretrained PointNet features ("lidar", "features"),
# computed once per frame by the PointNetFeatures transform (conf/transforms/).
defaults:
  - mlp
  - _self_
use_features: true
