"""``uav-eval``: fly N evaluation episodes and write ``eval.json`` and a top-down PNG in the run folder.

    uav-eval checkpoint=baseline episodes=5 track=soccer_medium

``record=true`` also writes every episode as ``<run>/episodes/ep_<n>.mcap`` (Foxglove schemas; see
``uav_torchrl/recording/mcap_writer.py`` and ``uav-replay``).

``checkpoint=PATH`` loads a ``uav-train`` checkpoint and flies its deterministic policy (with the point-cloud
transforms it was trained with) against the rival; the baseline lap time is the rival's in the same
episodes. Its episodes fly ``num_envs`` (16) at a time in one batched env, episode ``i`` from seed
``seed + i`` as one env flies it (``record=true`` flies them one at a time). ``checkpoint=baseline`` flies the rival's spline planner on the agent's drone; the rival itself
is then switched off (it would fly the same line) and the baseline lap time is the planner's own.
``baseline.max_speed / max_accel / tracking`` change the planner (e.g. to the imitation teacher's) and
``baseline.with_rival=true`` keeps the rival flying:

    uav-eval checkpoint=baseline baseline.max_speed=12 baseline.max_accel=8 baseline.with_rival=true track=random
"""

from __future__ import annotations

import math

import hydra
from omegaconf import DictConfig

from .app import CONFIG_PATH, clean_errors, run_dir
from .schema import EvalConfig, validate


def format_summary(summary: dict) -> str:
    def fmt(v):
        if isinstance(v, list):  # an interval
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else (f"{v:.3f}" if isinstance(v, float) else str(v))

    keys = ("episodes", "completion_rate", "completion_rate_ci95", "gates_passed_mean", "collision_rate", "lap_time_median_s", "baseline_lap_time_median_s")
    return "\n".join(f"{k:>28}: {fmt(summary[k])}" for k in keys)


@hydra.main(version_base=None, config_path=CONFIG_PATH, config_name="eval")
@clean_errors
def main(cfg: DictConfig) -> None:
    params = validate(cfg, EvalConfig)
    from .evaluation import evaluate  # torch, TorchRL and the simulator load after the config is known good

    out = run_dir()
    summary = evaluate(params, out)
    print(format_summary(summary))
    print(f"wrote {out / 'eval.json'}")


if __name__ == "__main__":
    main()
