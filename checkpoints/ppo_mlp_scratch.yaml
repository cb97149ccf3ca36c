# The config of checkpoints/ppo_mlp_scratch.pt: PPO from scratch, no planner in its learning signal
# (algo.warm_start.frames=0; the rival flies as in every task). State only (model=mlp transforms=none), seed 0.
# Two runs, the second resuming the first's last.pt (docs/scratch.md, probes 7 and 9):
#   uav-train experiment=scratch model=mlp transforms=none seed=0 collector.total_frames=348160 'train.stages=[]'   (it ran with 786432, stopped there by hand)
#   uav-train experiment=scratch model=mlp transforms=none seed=0 collector.total_frames=786432 'train.stages=[]' env.gate_scales=[1.0] env.spawn=mixed resume=<first run>/checkpoints/last.pt
# This file: the second run's config; its best.pt by the run's rule (the evaluation at 786,432 frames).
# It had the reward's gate-frame penalty (reward.gate_potential: 1.0 below); the preset drops it since 2026-12-21:
# add reward.gate_potential=1 to the commands above to repeat it ('train.stages=[]': the runs predate the preset's stages).
seed: 0
env:
  world:
    physics_hz: 240
    control_hz: 20
    field_size:
    - 105.0
    - 68.0
    gate_bar_width: 0.15
    gate_depth: 0.15
    takeoff_height: 0.5
    wind:
      enabled: false
      steady:
      - 0.0
      - 0.0
      - 0.0
      gust_sigma: 1.0
      gust_time_constant: 2.0
  drone:
    mass: 0.8
    arm_length: 0.109
    inertia:
    - 0.0035
    - 0.0035
    - 0.006
    kf: 8.47e-09
    km: 2.12e-10
    thrust_to_weight: 4.2
    motor_time_constant: 0.02
    drag_xy: 0.1
    drag_z: 0.15
    body_size:
    - 0.3
    - 0.3
    - 0.08
  controller:
    velocity_p: 4.0
    velocity_i: 1.0
    vertical_p: 5.0
    attitude_p: 12.0
    yaw_p: 4.0
    rate_p: 30.0
    yaw_rate_p: 10.0
    max_tilt_deg: 60.0
    max_body_rate: 8.0
    integral_limit: 3.0
  action:
    max_speed: 15.0
    max_yaw_rate: 3.0
  laps: 1
  max_distance: 30.0
  time_limit_s: 20.0
  max_steps: null
  spawn: mixed
  start_jitter:
    position_m: 0.5
    yaw_deg: 10.0
  gate_jitter:
    position_m: 0.3
    yaw_deg: 0.0
  gate_scales:
  - 1.0
  observed_gates: 2
  state_frame: heading
  track_file: null
track:
  name: soccer_easy
  start:
    x: -8.0
    'y': -15.0
    z: 0.1
    yaw_deg: 0.0
  gates:
  - x: 0.0
    'y': -15.0
    z: 2.0
    yaw_deg: -0.0
    size: 1.6
  - x: 12.5
    'y': -12.99
    z: 2.0
    yaw_deg: 19.1
    size: 1.6
  - x: 21.65
    'y': -7.5
    z: 2.0
    yaw_deg: 46.1
    size: 1.6
  - x: 25.0
    'y': 0.0
    z: 2.0
    yaw_deg: 90.0
    size: 1.6
  - x: 21.65
    'y': 7.5
    z: 2.0
    yaw_deg: 133.9
    size: 1.6
  - x: 12.5
    'y': 12.99
    z: 2.0
    yaw_deg: 160.9
    size: 1.6
  - x: 0.0
    'y': 15.0
    z: 2.0
    yaw_deg: 180.0
    size: 1.6
  - x: -12.5
    'y': 12.99
    z: 2.0
    yaw_deg: -160.9
    size: 1.6
  - x: -21.65
    'y': 7.5
    z: 2.0
    yaw_deg: -133.9
    size: 1.6
  - x: -25.0
    'y': 0.0
    z: 2.0
    yaw_deg: -90.0
    size: 1.6
  - x: -21.65
    'y': -7.5
    z: 2.0
    yaw_deg: -46.1
    size: 1.6
  - x: -12.5
    'y': -12.99
    z: 2.0
    yaw_deg: -19.1
    size: 1.6
lidar:
  channels: 16
  rays_per_channel: 48
  vertical_fov_deg:
  - -15.0
  - 15.0
  horizontal_fov_deg: 90.0
  range_min: 0.3
  range_max: 40.0
  noise:
    enabled: true
    range_sigma: 0.03
    dropout: 0.01
    spurious: 0.002
rival:
  enabled: true
  mode: auto
  max_speed: 10.0
  max_accel: 5.0
  laps: 2
  start_offset:
  - 0.0
  - -2.0
  - 0.0
  position_gain: 3.0
  lookahead_s: 0.25
  yaw_gain: 3.0
reward:
  progress: 1.0
  gate_pass: 5.0
  gate_potential: 1.0
  crash: 5.0
  lost: 10.0
  time: 0.5
  smoothness: 0.0
  potential_margin: 0.5
  potential_depth: 1.0
model:
  hidden:
  - 256
  - 256
  distribution: tanh_normal
  use_features: false
  feature_dim: 256
  feature_scale: 1.0
  std:
    init: 0.15
    step: 0.025
    every_frames: 250000
    floor: 0.05
    learned: false
  encoder:
    pretrained: shipped
    freeze: true
    shared: false
    widths:
    - 64
    - 128
    - 256
    points_key:
    - lidar
    - points_dn
    mask_key:
    - lidar
    - keep
algo:
  lr: 0.0003
  clip_epsilon: 0.2
  epochs: 8
  minibatch_size: 256
  gamma: 0.99
  lmbda: 0.95
  entropy_coeff: 0.0
  critic_coeff: 0.5
  max_grad_norm: 1.0
  normalize_advantage: true
  anneal_lr: false
  critic_loss: smooth_l1
  warm_start:
    frames: 0
    teacher_speed: 15.0
    teacher_accel: 10.0
    action_noise: 0.05
    rounds: 3
    epochs: 30
    lr: 0.001
    minibatch_size: 256
    critic_batches: 4
    features: false
collector:
  kind: multi_sync
  total_frames: 786432
  frames_per_batch: 4096
  workers: 2
  envs_per_worker: 16
  ray_num_cpus: null
  worker_timeout_s: 600.0
  reset_each_batch: false
train:
  eval_every_frames: 131072
  eval_episodes: 16
  checkpoint_every_frames: 131072
  plot_every_batches: 5
  select: best_eval
  record_every_episodes: 0
  eval_env:
    spawn: start
    time_limit_s: 60.0
    gate_scales:
    - 1.0
logger:
  tensorboard: true
transforms: []
device: auto
resume: runs/2026-12-18-scratch-E-seed0/checkpoints/last.pt
