# uav-bench: speed measurements, printed as a table and written to <run>/bench.json.
defaults:
  - bench_schema
  - env: race
  - track: soccer_easy
  - lidar: vlp16_front
  - rival: spline
  - reward: progress
  - obstacles: none
  - transforms: full
  - _self_

seed: 0
steps: 3000
resets: 200
repeats: 3
parts: [env]                 # env | train | transforms | batch | export
batch_sizes: [1, 4, 16, 64]  # envs per process timed by the batch part (TorchRL env, raw floor, RSS)
collector_batch_sizes: [16]  # ... and by its collector rows (full chain + PointNet policy vs one env)
collector_lidar_rates_hz: [10.0]  # ... again with the LiDAR at these rates (Hz; must divide env.world.control_hz)
export_checkpoint: checkpoints/ppo_pointnet_soccer_easy.pt  # the policy the export part times (one step)
export_formats: [pt2, aoti, onnx]  # the exported paths it times beside the Python path (pt2 always)

hydra:
  callbacks:
    run_lock: {_target_: uav_torchrl.cli.app.RunFolderLock}  # one run per folder
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}-bench
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-bench
    subdir: ${hydra.job.num}
