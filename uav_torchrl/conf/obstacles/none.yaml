# @package _global_
# No obstacles: the course is the gates alone (every task before obstacles existed; draws nothing). The
# other obstacles.* keys keep their defaults (those of static.yaml); the wind is left as the env group has it.
obstacles:
  kind: none
