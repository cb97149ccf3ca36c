#!/bin/bash
# The two-stage scratch recipe for one seed, then make eval's evaluation of stage 2's best.pt.
#   docs/results/scratch_probes/two_stage.sh SEED [mlp|pointnet]     (run from the repository root)
# mlp: state only (model=mlp transforms=none); pointnet: the full chain and the frozen shipped encoder.
# A finished stage (its summary.json) is skipped; RESUME1= / RESUME2=<stage folder>/checkpoints/last.pt
# resumes a cut-off one. Runs go to runs/scratch-<model>-seed<SEED>-{stage1,stage2,eval}.
set -euo pipefail
S=${1:?seed}; M=${2:-mlp}; B=runs/scratch-$M-seed$S; BIN=${BIN:-.venv/bin}
case $M in
  mlp) ARGS="model=mlp transforms=none" ;;
  pointnet) ARGS="model=pointnet transforms=full" ;;
  *) echo "model must be mlp or pointnet, got $M" >&2; exit 2 ;;
esac
[ -f $B-stage1/summary.json ] || nice -n 5 $BIN/uav-train experiment=scratch $ARGS seed=$S collector.total_frames=348160 \
    hydra.run.dir=$B-stage1 ${RESUME1:+resume=$RESUME1}
[ -f $B-stage2/summary.json ] || nice -n 5 $BIN/uav-train experiment=scratch $ARGS seed=$S collector.total_frames=786432 \
    env.gate_scales=[1.0] env.spawn=mixed resume=${RESUME2:-$B-stage1/checkpoints/last.pt} hydra.run.dir=$B-stage2
nice -n 5 $BIN/uav-eval checkpoint=$B-stage2/checkpoints/best.pt episodes=100 env.start_jitter.position_m=0.5 \
    env.start_jitter.yaw_deg=10 env.gate_jitter.position_m=0.3 hydra.run.dir=$B-eval
