"""``uav-train``: PPO on the gate race (Hydra app; ``-m`` for sweeps).

    uav-train experiment=quick
    uav-train -m seed=0,1,2 algo.lr=1e-4,3e-4
    uav-train resume=runs/2026-12-13/12-00-00-train/checkpoints/last.pt
    uav-train experiment=scratch model=mlp transforms=none     # two stages in one run (train.stages)
"""

from __future__ import annotations

import json

import hydra
from omegaconf import DictConfig

from ..algo.ppo import train
from ..algo.stages import train_in_stages
from ..files.atomic import atomic_write_json
from .app import CONFIG_PATH, clean_errors, run_dir
from .schema import validate
from .train_schema import TrainConfig, register

register()


@hydra.main(version_base=None, config_path=CONFIG_PATH, config_name="train")
@clean_errors
def main(cfg: DictConfig) -> None:
    params = validate(cfg, TrainConfig)
    out = run_dir()
    summary = train_in_stages(params, out, train) if params.train.stages else train(params, out)
    atomic_write_json(out / "summary.json", summary)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
