# uav-dataset: fly the baseline planner with perturbations and record LiDAR scans + simulator truth.
# Writes a scan dataset (train/ + val/ TensorDict memmaps and meta.json; see uav_torchrl/data/scans.py)
# to `out` (default <run>/dataset). Same seed and overrides = the same data.
defaults:
  - dataset_schema
  - env: race
  - track: random
  - lidar: vlp16_front
  - rival: spline
  - reward: progress
  - obstacles: none
  - _self_

seed: 0
out: null
train_scans: 4000
val_scans: 1000
every: 2                     # record every k-th env step (20 Hz control: 10 scans/s of flight)
max_episode_steps: 120       # 6 s of flight, then a new episode (a new random track and rival start)
speed_range: [4.0, 12.0]     # m/s, the planner's speed drawn per episode
action_noise: 0.05           # per-step Gaussian noise on the normalised action (+ a per-episode bias)
# the rival's start offset, drawn per episode (m, start-yaw frame: x ahead, y left, z up), so the scans
# hold the rival drone from 1 m to 12 m away; null keeps rival.start_offset
rival_offset_box: [[1.0, 12.0], [-2.5, 2.5], [0.0, 1.0]]
num_envs: 1                  # races flown at once in one world (the data differ from num_envs=1; each is byte-identical run to run)
overwrite: false

env:
  start_jitter: {position_m: 0.5, yaw_deg: 10.0}
  gate_jitter: {position_m: 0.3, yaw_deg: 5.0}

hydra:
  callbacks:
    run_lock: {_target_: uav_torchrl.cli.app.RunFolderLock}  # one run per folder
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}-dataset
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-dataset
    subdir: ${hydra.job.num}
