# uav-replay: summarise a recorded episode (MCAP from `uav-eval record=true`) and draw it.
# Writes <run>/replay_topdown.png (and replay.mp4 or replay.gif with video=true).
defaults:
  - replay_schema
  - _self_

path: ???
recover: false
video: false
video_fps: 10
video_max_frames: 150
out: null

hydra:
  callbacks:
    run_lock: {_target_: uav_torchrl.cli.app.RunFolderLock}  # one run per folder
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}-replay
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-replay
    subdir: ${hydra.job.num}
