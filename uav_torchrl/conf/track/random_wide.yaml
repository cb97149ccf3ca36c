# @package track
# The procedural generator widened towards the tracks people draw: smaller loops (scaled 0.5-1x),
# rounder or longer ones (stretch 1.0-1.6 along the pitch), a fourth harmonic for bays and sharper
# right turns, gates from 1.2 to 5.0 m high, 10 to 12 gates. A new loop at every reset, like track=random;
# the hand-drawn tracks that judge it stay out of training. docs/held_out_tracks.md compares the two
# generators with the drawn tracks.
name: random
generator:
  seed: null
  per_episode: true
  n_gates: [10, 12]
  radius_range: [14.0, 26.0]
  scale_range: [0.5, 1.0]
  height_range: [1.2, 5.0]
  aspect_range: [1.0, 1.6]
  harmonics: 4
  size: 1.6
