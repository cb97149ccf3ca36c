# uav-train: PPO-PointNet on the gate race (`make run`).
# The groups below give each part its generic defaults (`algo/ppo.yaml` is plain PPO); `recipe/race.yaml`
# is the recipe tuned to race, laid over them: what `uav-train` runs. `recipe=none` runs the groups'
# defaults alone. `experiment=quick` for a minutes-long run, `experiment=paper` for the seed paper's
# hyperparameters (both on top of the recipe); overrides: key=value, -m for sweeps.
defaults:
  - train_schema
  - env: race
  - track: soccer_easy
  - lidar: vlp16_front
  - rival: spline
  - reward: progress
  - obstacles: none
  - transforms: full
  - model: pointnet
  - algo: ppo
  - collector: multi_sync
  - logger: default
  - recipe: race
  - _self_
  - optional experiment: null

seed: 0
device: auto
resume: null

hydra:
  callbacks:
    run_lock: {_target_: uav_torchrl.cli.app.RunFolderLock}  # one run per folder
    continue_run: {_target_: uav_torchrl.cli.train.ContinueRunFolder}  # a folder's own run continues; another's is refused
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}-train
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-train
    subdir: ${hydra.job.num}
