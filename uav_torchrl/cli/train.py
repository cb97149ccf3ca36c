"""``uav-train``: PPO on the gate race (Hydra app; ``-m`` for sweeps).

    uav-train experiment=quick
    uav-train -m seed=0,1,2 algo.lr=1e-4,3e-4
    uav-train resume=runs/2026-12-13/12-00-00-train/checkpoints/last.pt
    uav-train experiment=scratch model=mlp transforms=none     # three stages in one run (train.stages)

The same command into the same run folder (``hydra.run.dir=``) again continues a run that was cut off
(``algo/run_folder.py``).
"""

from __future__ import annotations

import copy
import json
import sys
from typing import Any

import hydra
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, open_dict, read_write

from ..algo.run_folder import continuation
from ..algo.stages import train_in_stages
from ..files.atomic import atomic_write_json
from .app import CONFIG_PATH, clean_errors, run_dir
from .schema import validate
from .train_schema import TrainConfig, register

register()


class ContinueRunFolder(Callback):
    """Hydra callback (after ``RunFolderLock``): refuses a run folder that holds a run of another config
    before Hydra writes its ``.hydra/`` files into it, so the folder's record of that run stays as it was."""

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        task = copy.deepcopy(config)  # the task's config, as Hydra hands it to main
        with read_write(task), open_dict(task):
            del task["hydra"]
        try:
            params = validate(task, TrainConfig)
        except Exception:  # noqa: BLE001  (a bad value: main reports it the usual way)
            return
        try:
            continuation(params, config.hydra.run.dir)
        except ValueError as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)


@hydra.main(version_base=None, config_path=CONFIG_PATH, config_name="train")
@clean_errors
def main(cfg: DictConfig) -> None:
    params = validate(cfg, TrainConfig)
    from ..algo.ppo import train  # torch, TorchRL and the simulator load after the config is known good

    out = run_dir()
    if params.train.stages:
        summary = train_in_stages(params, out, train)
    else:
        found = continuation(params, out)
        if found.finished:
            print(f"uav-train: the run in {out} is finished ({found.frames} frames, collector.total_frames="
                  f"{params.collector.total_frames}); nothing to do (a larger collector.total_frames extends it)")
            return
        if found.resume and not params.resume:
            print(f"uav-train: continuing the run in {out} from {found.resume} ({found.frames} frames)", flush=True)
        params.resume = found.resume
        summary = train(params, out)
    atomic_write_json(out / "summary.json", summary)
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
