# @package _global_
# Dynamic obstacles (sim/obstacles.py): spheres floating across the legs of the lap at the leg's height,
# back and forth (sinusoidally or at a constant speed), up to 4 m/s, a new layout every episode; wind gusts on.
defaults:
  - static
  - _self_
obstacles:
  kind: dynamic
