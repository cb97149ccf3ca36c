# @package _global_
# PPO-PointNet among static obstacles (issue 18): the default recipe (a privileged teacher's DAgger warm
# start, then PPO) on obstacles=static, the student seeing them only through its point cloud. The teacher
# is the obstacle-aware planner (it reads the layout, as the rival does: sim/detour.py); the chain is
# transforms=obstacles (the segmentation net with an obstacle class keeps the obstacles' points, and the
# frozen PointNet's features of the kept points and the nearest obstacle point per bearing sector,
# ObstacleSectors, are the policy's inputs beside the state, which never holds an obstacle). Wind gusts are on (the obstacle group sets them). docs/obstacles.md has the results.
defaults:
  - override /obstacles: static
  - override /transforms: obstacles
model:
  sectors: 9                 # also read ("lidar", "sectors"): the nearest obstacle per 10-deg bearing (ObstacleSectors)
algo:
  anchor_coeff: 0.0         # PPO moves far from the imitated student here (1-4 -> 9-10 laps of 10); the anchor is untried among obstacles
  # the teacher flies its own path with noise on the executed action (DART, one round: from a student's
  # off-line state the planner's label can point across the obstacle it planned around), between the
  # default teacher's limits and the rival's (at the rival's own the student meets it); docs/obstacles.md
  warm_start: {frames: 60000, rounds: 1, action_noise: 0.1, teacher_speed: 12.0, teacher_accel: 7.0}
collector:
  total_frames: 393216       # 96 batches: PPO raised the periodic evaluation from 4/10 laps to 10/10 (seed 0)
