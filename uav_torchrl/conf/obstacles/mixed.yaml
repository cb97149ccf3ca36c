# @package _global_
# Static and dynamic obstacles in one layout (sim/obstacles.py): each obstacle is a moving sphere with
# probability obstacles.moving_fraction, else a pillar, panel or box; a new layout every episode; wind gusts on.
defaults:
  - static
  - _self_
obstacles:
  kind: mixed
