# uav-train: PPO on the gate race. `uav-train experiment=quick` for a minutes-long run,
# `experiment=paper` for the seed paper's hyperparameters; overrides: key=value, -m for sweeps.
defaults:
  - train_schema
  - env: race
  - track: soccer_easy
  - lidar: vlp16_front
  - rival: spline
  - reward: progress
  - transforms: none
  - model: mlp
  - algo: ppo
  - collector: multi_sync
  - logger: default
  - _self_
  - optional experiment: null

seed: 0
device: auto
resume: null

train:
  eval_every_frames: 100000
  eval_episodes: 10
  checkpoint_every_frames: 100000
  plot_every_batches: 5
  select: best_eval          # best.pt = the checkpoint with the best periodic deterministic evaluation
  record_every_episodes: 0   # K > 0: every K-th training episode of each env -> <run>/episodes/ep_<n>.mcap

hydra:
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}-train
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-train
    subdir: ${hydra.job.num}
