# @package _global_
# PPO from scratch: no planner anywhere in the agent's learning signal (no warm start, no teacher labels
# or actions; the rival flies as in every task). The frozen pretrained encoder is allowed: perception,
# not behaviour. Work in progress (issue 17); docs/scratch.md has the probes behind each choice:
# - the state in the heading frame, the action's: "fly at the gate" is then a linear map (in the body
#   frame a pitched drone sees the gate ahead above it);
# - gate openings scaled x1, x1.5 or x2 per episode: the exploration noise PPO needs to move its mean
#   crashes at almost every 1.6 m gate (a scripted pilot with std 0.15 passes 2.8 gates an episode at
#   x1, 9.1 at x1.5); with x1 only, every probe settled on parking in front of the first gate;
# - a small exploration std (0.15 -> 0.05) and a time cost (0.5 a second): with std 0.3 the noise alone
#   climbs the drone away (the thrust saturates upwards sooner than downwards);
# - spawns over the whole lap, short episodes; a larger gate bonus and a smaller crash penalty than the
#   imitation recipe's, and no gate-frame penalty: paid every step near the frame (up to 20 a second), it
#   made an exploring policy park out of its reach, above the gate (3 of 4 seeds hovered with it, 0 of 4
#   without: docs/scratch.md, "The hover is the gate-frame penalty's");
# - 4096 frames a batch in minibatches of 256: 4x the updates per frame of 8192 / 1024, which learned
#   ~2x faster per frame.
# - three stages (train.stages): the scaled gates and mid-lap spawns up to 348,160 frames, then the nominal
#   gates only and half the spawns at the start (take-offs), to 786,432: the policy of the first stage
#   passes ~8.5 gates a training episode but rarely takes off and laps on the nominal gates; then, to
#   1,048,576, the std held at 0.05 (the schedule's floor, reached at once) and twice the time cost: in 3 of 3
#   seeds it took the laps from 99-100/100 with 0-1 gate hits at 0.84-0.90x the rival's lap to 100/100, no
#   hit, 0.825-0.845x (docs/scratch.md, "A third stage"; at std 0.025 a fourth stage collapsed).
# The periodic evaluation flies the nominal gates from the start; best.pt is the best of them over all stages.
# The default model is PPO-PointNet (the full chain and the frozen encoder's features + the state);
# `model=mlp transforms=none` is the state-only policy.
env:
  spawn: random_segment
  time_limit_s: 20.0
  state_frame: heading
  gate_scales: [1.0, 1.5, 2.0]
reward:
  gate_pass: 5.0
  crash: 5.0
  time: 0.5
  gate_potential: 0.0
model:
  std: {init: 0.15, step: 0.025, every_frames: 250000, floor: 0.05, learned: false}
  feature_scale: 0.03  # PointNet features x 0.03 before the heads: at 1.0 Adam's steps on the zero-initialised
                       # feature weights swamped the state (0 gates at 139k frames vs 3.3 with 0.1); at 0.1 seed 2
                       # hovered, at 0.03 seeds 0, 1, 2 lap (docs/scratch.md); state-only: no effect
algo:
  anchor_coeff: 0.0         # no warm start: the reference would be the random initial policy
  lr: 3.0e-4
  epochs: 8
  minibatch_size: 256
  critic_loss: smooth_l1
  warm_start: {frames: 0}
collector:
  total_frames: 1048576
  frames_per_batch: 4096
train:
  eval_every_frames: 131072
  eval_episodes: 16
  eval_env: {spawn: start, time_limit_s: 60.0, gate_scales: [1.0]}
  checkpoint_every_frames: 131072
  stages:
    - {from_frames: 348160, env: {gate_scales: [1.0], spawn: mixed}}
    - {from_frames: 786432, reward: {time: 1.0}, model: {std: {init: 0.05}}}
