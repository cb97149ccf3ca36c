# @package collector
# One process (Collector): simplest, and bitwise reproducible.
defaults:
  - multi_sync
  - _self_
kind: sync
workers: 1
