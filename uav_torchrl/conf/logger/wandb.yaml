# @package logger
# TensorBoard and Weights & Biases (offline by default: logger.wandb_mode=online to stream).
defaults:
  - default
  - _self_
wandb: true
