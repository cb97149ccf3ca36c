# @package _global_
# No recipe: every group's own defaults (algo/ppo.yaml, model/pointnet.yaml, collector/multi_sync.yaml, ...).
