# @package collector
# TorchRL's RayCollector: the path past one machine (pip install ".[distributed]").
# Here it starts a local Ray instance of ray_num_cpus CPUs.
defaults:
  - multi_sync
  - _self_
kind: ray
