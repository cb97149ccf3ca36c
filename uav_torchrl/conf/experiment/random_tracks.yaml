# @package _global_
# The curriculum for generalisation: the default recipe trained on procedural tracks, a new loop at every
# reset, so the policy learns to fly to the next gates it observes instead of one course. Since 2026-12-21
# the widened generator (track=random_wide: 10-12 gates, smaller, rounder and higher loops, more bays) and
# 90k imitation frames (30k on track=random before): on the five hand-drawn tracks
# 40/50, 50/50 and 50/50 laps in seeds 0-2, and >= 49/50 unseen generator tracks each, where the 30k
# policy of track=random lapped 20/50 drawn ones (docs/held_out_tracks.md). Run with collector.total_frames=4096
# (one PPO batch after the imitation) as the shipped policy was. The imitation teacher plans each new track at reset. The periodic evaluation
# flies unseen tracks (the evaluation env's own seeds) from the start, 60 s long: a policy that hovers
# would otherwise spend the 300 s timer on each of them.
# The teacher flies 12 m/s / 8 m/s^2: at the rival's own 10 m/s / 5 m/s^2 the planner starts beside the
# rival and flies into it within the first gates (`uav-eval checkpoint=baseline baseline.with_rival=true
# baseline.tracking=path track=random seed=500000 episodes=20 env.time_limit_s=40`: 0/20 laps, 20 collisions
# with the rival), at 12 / 8 it gets ahead first (20/20). (The default 15 / 10 teacher with 2 observed
# gates gave a student that passed 1.7 gates per unseen track; 15 / 10 with 3 is not measured.) Before 2026-12-21 (track=random, 30k imitation frames, seed 0): the imitated policy lapped
# 19/20 unseen random tracks with the rival on (median lap 0.78x the rival's).
defaults:
  - override /track: random_wide
env:
  observed_gates: 3
algo:
  warm_start: {frames: 90000, teacher_speed: 12.0, teacher_accel: 8.0}
train:
  eval_env: {spawn: start, time_limit_s: 60.0}
