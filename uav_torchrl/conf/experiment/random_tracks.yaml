# @package _global_
# The curriculum for generalisation: the default recipe trained on procedural tracks, a new 12-gate loop
# at every reset (track=random, per_episode), so the policy learns to fly to the next gates it observes
# instead of one course. The imitation teacher plans each new track at reset. The periodic evaluation
# flies unseen tracks (the evaluation env's own seeds) from the start, 60 s long: a policy that hovers
# would otherwise spend the 300 s timer on each of them.
# The teacher flies 12 m/s / 8 m/s^2: at the rival's own 10 m/s / 5 m/s^2 the planner starts beside the
# rival and flies into it within the first gates (`uav-eval checkpoint=baseline baseline.with_rival=true
# baseline.tracking=path track=random seed=500000 episodes=20 env.time_limit_s=40`: 0/20 laps, 20 collisions
# with the rival), at 12 / 8 it gets ahead first (20/20). (The default 15 / 10 teacher with 2 observed
# gates gave a student that passed 1.7 gates per unseen track; 15 / 10 with 3 is not measured.) Measured (seed 0, 30k imitation frames, `collector.total_frames=4096`): the imitated policy
# laps 19/20 unseen random tracks with the rival on (median lap 0.78x the rival's). README "Generalisation".
defaults:
  - override /track: random
env:
  observed_gates: 3
algo:
  warm_start: {teacher_speed: 12.0, teacher_accel: 8.0}
train:
  eval_env: {spawn: start, time_limit_s: 60.0}
