# @package _global_
# The curriculum for generalisation: the default recipe trained on procedural tracks, a new 12-gate loop
# at every reset (track=random, per_episode), so the policy learns to fly to the next gates it observes
# instead of one course. The imitation teacher plans each new track at reset. The periodic evaluation
# flies unseen tracks (the evaluation env's own seeds) from the start, 60 s long: a policy that hovers
# would otherwise spend the 300 s timer on each of them.
# Measured (seed 0, 30k imitation frames, 10 unseen tracks): with the default teacher (15 m/s, 10 m/s^2)
# and 2 observed gates the student passed 1.7 gates and crashed 10/10; with the teacher at the rival's
# 10 m/s / 5 m/s^2 and 3 observed gates it laps 6/10 (9.2 gates). README "Generalisation".
defaults:
  - override /track: random
env:
  observed_gates: 3
algo:
  warm_start: {teacher_speed: 10.0, teacher_accel: 5.0}
train:
  eval_env: {spawn: start, time_limit_s: 60.0}
