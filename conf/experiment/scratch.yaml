# @package _global_
# PPO from scratch: no planner anywhere in the agent's learning signal (no warm start, no teacher labels
# or actions; the rival flies as in every task). The frozen pretrained encoder is allowed: perception,
# not behaviour. Work in progress (issue 17): the choices below are the first probe's, README "PPO from
# scratch" reports what they gave.
# - spawns over the whole lap, short episodes: every segment is practised from the first batch;
# - a larger gate bonus and a smaller crash penalty than the imitation recipe: with crash 10 and bonus 2,
#   PPO from scratch settled on hovering (a crash costs more than the progress it risks);
# - an exploration std that starts large and shrinks by schedule, a larger step than fine-tuning.
env:
  spawn: random_segment
  time_limit_s: 20.0
reward:
  gate_pass: 5.0
  crash: 5.0
model:
  std: {init: 0.3, step: 0.05, every_frames: 200000, floor: 0.1, learned: false}
algo:
  lr: 3.0e-4
  epochs: 8
  minibatch_size: 1024
  critic_loss: smooth_l1
  warm_start: {frames: 0}
collector:
  total_frames: 1048576
  frames_per_batch: 8192
train:
  eval_every_frames: 131072
  eval_episodes: 16
  checkpoint_every_frames: 131072
