"""Perception oracle: ``uav-eval`` of an obstacle policy with its sectors read from the simulator's truth.

The policy, the env, the episodes and the rest of the chain are those of ``uav-eval checkpoint=C ...``; only
``ObstacleSectors`` reads the noise-free ray hits and their truth labels (``("truth", "points")``,
``("truth", "labels")``: every ray, before the voxel grid) instead of the denoised cloud and the
segmentation's labels (the env writes the truth because a stage reads it). What the policy then gets is what a perfect obstacle detector would give it, so
the difference to the plain ``uav-eval`` on the same episodes is what perception costs the result.

    python docs/results/obstacles_perception_oracle/oracle_eval.py <out dir> checkpoint=<ckpt> obstacles=dynamic \
        episodes=100 seed=100000 env.start_jitter.position_m=0.5 env.start_jitter.yaw_deg=10 env.gate_jitter.position_m=0.3
"""

import sys
from pathlib import Path

from hydra import compose, initialize_config_dir

from uav_torchrl.cli import eval as eval_cli
from uav_torchrl.cli.app import CONFIG_PATH
from uav_torchrl.cli.schema import EvalConfig, validate

TRUTH_KEYS = [["truth", "points"], ["truth", "labels"], ["truth", "labels"]]  # as conf/transforms/obstacles_truth.yaml


def oracle_pipeline(chain, model):
    stages = policy_pipeline(chain, model)
    for stage in stages:
        if stage["name"] == "ObstacleSectors":
            stage["in_keys"] = TRUTH_KEYS
    assert any(s.get("in_keys") == TRUTH_KEYS for s in stages), "the policy's chain has no ObstacleSectors"
    return stages


policy_pipeline = eval_cli.policy_pipeline
eval_cli.policy_pipeline = oracle_pipeline

if __name__ == "__main__":
    out = Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    with initialize_config_dir(config_dir=CONFIG_PATH, version_base=None):
        cfg = compose("eval", overrides=sys.argv[2:] + ["plot=false"])
    summary = eval_cli.evaluate(validate(cfg, EvalConfig), out)
    print(eval_cli.format_summary(summary))
    print("collisions by cause:", summary["collisions_by_cause"])
