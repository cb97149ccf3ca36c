# @package lidar
# The default pattern without sensor noise (for datasets of clean scans and debugging).
defaults:
  - vlp16_front
  - _self_
noise:
  enabled: false
