#!/bin/bash
# Re-validation of the shipped policies under the one LiDAR noise model, run from a clone of 12a9e00 on 2026-12-20
cd <clone>
PY="env PYTHONPATH=<clone> nice -n 5 .venv/bin/python -m uav_torchrl.cli.eval"
J="env.start_jitter.position_m=0.5 env.start_jitter.yaw_deg=10 env.gate_jitter.position_m=0.3"
R=runs/reval
$PY checkpoint=checkpoints/ppo_pointnet_soccer_easy.pt episodes=100 $J hydra.run.dir=$R/soccer_easy > $R/soccer_easy.log 2>&1
$PY checkpoint=checkpoints/ppo_pointnet_scratch.pt episodes=100 $J lidar.rate_hz=10 hydra.run.dir=$R/pointnet_scratch > $R/pointnet_scratch.log 2>&1
$PY checkpoint=checkpoints/ppo_mlp_scratch.pt episodes=100 $J hydra.run.dir=$R/mlp_scratch > $R/mlp_scratch.log 2>&1
$PY checkpoint=checkpoints/ppo_pointnet_random_tracks.pt track=random seed=500000 episodes=20 env.time_limit_s=40 hydra.run.dir=$R/random_tracks > $R/random_tracks.log 2>&1
echo done > $R/DONE
