# uav-eval: evaluate a checkpoint (or checkpoint=baseline, the spline planner) over N episodes.
# Writes <run>/eval.json and <run>/topdown.png.
defaults:
  - eval_schema
  - env: race
  - track: soccer_easy
  - lidar: vlp16_front
  - rival: spline
  - reward: progress
  - obstacles: none
  - _self_

seed: 0
checkpoint: baseline
episodes: 10
record: false
plot: true

hydra:
  callbacks:
    run_lock: {_target_: uav_torchrl.cli.app.RunFolderLock}  # one run per folder
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}-eval
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-eval
    subdir: ${hydra.job.num}
