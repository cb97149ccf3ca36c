# @package track
# A seeded procedural generator of valid 12-gate counter-clockwise loops on the pitch.
# seed: null draws from the env's seed; per_episode: a new track at every reset.
name: random
generator:
  seed: null
  per_episode: true
  n_gates: 12
  radius_range: [14.0, 26.0]
  height_range: [1.5, 4.0]
  size: 1.6
