# @package _global_
# A minutes-long smoke run on this 2-core CPU: small batches, few frames, frequent evaluation.
collector:
  total_frames: 40960
  frames_per_batch: 4096
algo:
  epochs: 4
  minibatch_size: 512
  warm_start: {frames: 6000, rounds: 2, epochs: 15}
train:
  eval_every_frames: 20480
  eval_episodes: 2
  checkpoint_every_frames: 20480
  plot_every_batches: 2
