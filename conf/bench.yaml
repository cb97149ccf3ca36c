# uav-bench: speed measurements, printed as a table and written to <run>/bench.json.
defaults:
  - bench_schema
  - env: race
  - track: soccer_easy
  - lidar: vlp16_front
  - rival: spline
  - reward: progress
  - transforms: full
  - _self_

seed: 0
steps: 3000
resets: 200
repeats: 3
parts: [env]

hydra:
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}-bench
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-bench
    subdir: ${hydra.job.num}
