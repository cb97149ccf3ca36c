# @package _global_
# The recipe tuned to race on this CPU (`uav-train` runs it; `recipe=none` leaves the groups' defaults).
# Each value here replaces the group default it names (e.g. algo.lr: algo/ppo.yaml's 3e-4 -> 5e-5).
# - observation: state + the features of the pretrained PointNet after denoise + segmentation, computed
#   once per frame in the env (transforms=full, model=pointnet, model.encoder.freeze=true);
# - imitation warm start: DAgger from the baseline planner flown faster (15 m/s, 14 m/s^2), 30k frames,
#   then 4 critic-only batches, then PPO fine-tuning with a small exploration std (0.05) and a small
#   step (lr 5e-5, 5 epochs): at racing speed the gates leave +-0.65 m, an std of 0.15 makes the
#   planner itself hit them, and with std 0.1, lr 3e-4, 10 epochs PPO undid the warm start in 3 batches;
#   the student laps in about the teacher's time, and PPO held the 14 m/s^2 teacher's student in 3 of 3
#   seeds (9.60-9.83 s; at 10 m/s^2: 10.53-10.86 s, one seed with 2 collisions in 100) but undid those
#   of 15 and 16 m/s^2; the teacher launches straight at the first gate at the speed cap (its path's
#   schedule starts at 0 m/s: 0.5 s slower to the first gate), and with that launch the student laps in
#   9.27-9.34 s, which PPO alone then slowed or undid in 3 of 3 seeds; with a KL anchor to the imitated
#   policy (algo.anchor_coeff) PPO holds it and shortens the lap by 0.02-0.04 s in 3 of 3 (docs/lap_time.md);
# - training episodes: the goal's randomisation (start +-0.5 m / +-10 deg, gates +-0.3 m, rival on),
#   half of them spawned mid-track (env.spawn=mixed), 40 s long; the periodic evaluation flies from the
#   start with the full 300 s timer.
env:
  spawn: mixed
  time_limit_s: 40.0
  start_jitter: {position_m: 0.5, yaw_deg: 10.0}
  gate_jitter: {position_m: 0.3, yaw_deg: 0.0}
model:
  std: {init: 0.05, step: 0.0, every_frames: 100000, floor: 0.05, learned: false}
algo:
  lr: 5.0e-5
  minibatch_size: 512
  epochs: 5
  critic_loss: l2
  anchor_coeff: 1.0         # KL(imitated policy || actor) on PPO's states (algo/anchor.py); experiments without a warm start set 0
  warm_start: {frames: 30000, critic_batches: 4, teacher_accel: 14.0, teacher_launch: direct}
collector:
  total_frames: 98304       # 24 batches: the imitated policy laps at frame 0; the anchored PPO's best evaluations came at
                            # 33-66k frames in 3 of 3 seeds (docs/lap_time.md)
  frames_per_batch: 4096
  envs_per_worker: 16        # 2 workers x 16 races, each batch stepped in one PyBullet world

train:
  eval_every_frames: 32768
  eval_episodes: 10
  eval_env: {spawn: start, time_limit_s: 300.0}
  checkpoint_every_frames: 32768
  plot_every_batches: 5
  select: best_eval          # best.pt = the checkpoint with the best periodic deterministic evaluation (final: the last weights)
  record_every_episodes: 0   # K > 0: every K-th training episode of each env -> <run>/episodes/ep_<n>.mcap
