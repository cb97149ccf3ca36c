# @package _global_
# The curriculum for generalisation: the default recipe trained on procedural tracks, a new 12-gate loop
# at every reset (track=random, per_episode), so the policy learns to fly to the next gates it observes
# instead of one course. The imitation teacher plans each new track at reset. The periodic evaluation
# flies unseen tracks (the evaluation env's own seeds) from the start, 60 s long: a policy that hovers
# would otherwise spend the 300 s timer on each of them.
defaults:
  - override /track: random
train:
  eval_env: {spawn: start, time_limit_s: 60.0}
