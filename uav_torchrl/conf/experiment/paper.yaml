# @package _global_
# The seed paper's PPO-PointNet hyperparameters (its reference code's values; README, "The seed paper's ...").
# Stated by the paper: clip 0.2, gamma 0.99, lr 1e-4 for actor and critic (one Adam here, same rate),
# 40 epochs per update, an update every 2 x the episode step limit, a Gaussian policy whose std starts at
# 0.6 and drops by 0.05 every 250k steps. How we read what it leaves open:
# - "update every 2 x max episode steps": the episode limit is the 300 s timer = 6,000 steps at 20 Hz,
#   so 12,000 frames per batch;
# - the std "decays to 0.05" in the text, but its reference code lowers by 0.05 with a floor of 0.1: floor 0.1;
# - an untransformed Normal (the env clips actions to [-1, 1]), not a TanhNormal;
# - no minibatch size is given: 40 epochs of full-batch steps would be 40 updates per batch; we use
#   minibatches of 4,000 (3 per epoch, 120 updates per batch);
# - advantages: GAE with lambda 0.95 (the paper names no estimator); no entropy bonus; no LR annealing;
# - reward: the paper's terms (progress, gate potential, crash/lost termination); gate-pass bonus off;
# - from scratch: no imitation warm start, every episode from the start line, the 300 s timer.
env:
  spawn: start
  time_limit_s: 300.0
algo:
  anchor_coeff: 0.0         # no warm start: the reference would be the random initial policy
  lr: 0.0001
  clip_epsilon: 0.2
  epochs: 40
  minibatch_size: 4000
  gamma: 0.99
  lmbda: 0.95
  entropy_coeff: 0.0
  critic_loss: smooth_l1
  warm_start: {frames: 0}
collector:
  frames_per_batch: 12000
model:
  distribution: normal
  std: {init: 0.6, step: 0.05, every_frames: 250000, floor: 0.1, learned: false}
reward:
  gate_pass: 0.0
