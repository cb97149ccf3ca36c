"""``uav-pretrain``: train a point-cloud network on a scan dataset and write its weights.

    uav-pretrain task=denoise data=data/scans              # ScoreDenoise -> denoise.pt
    uav-pretrain task=segment data=data/scans              # PointSegmentation -> segment.pt (+ encoder)

``+params.<name>=value`` (Hydra adds the key) overrides the trainer's defaults (``uav_torchrl/models/denoise_training.py`` /
``segmentation_training.py``: ``DEFAULTS``). Weights and ``<task>_metrics.json`` are written atomically to
``out`` (default: the run folder); the command that ships them in ``transforms/weights/`` is printed.
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from .app import CONFIG_PATH, clean_errors, run_dir
from .schema import PretrainConfig, validate

TRAINERS = {
    "denoise": ("uav_torchrl.models.denoise_training", "train_denoise"),
    "segment": ("uav_torchrl.models.segmentation_training", "train_segmentation"),
}
WEIGHTS_DIR = Path(__file__).resolve().parents[2] / "transforms" / "weights"


def load_trainer(task: str):
    """The ``train_<task>(data_dir, out_dir, params, seed) -> dict`` function, imported lazily."""
    module_name, fn_name = TRAINERS[task]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            raise ValueError(f"task={task} needs {module_name}.{fn_name}, which is not installed in this checkout") from None
        raise
    fn = getattr(module, fn_name, None)
    if fn is None:
        raise ValueError(f"task={task}: {module_name} has no function {fn_name}")
    return fn


def pretrain(cfg: PretrainConfig, out: Path) -> dict:
    data = Path(cfg.data).absolute()
    if not (data / "meta.json").is_file():
        raise FileNotFoundError(f"data={cfg.data!r} is not a scan dataset (no meta.json); make one with uav-dataset")
    trainer = load_trainer(cfg.task)
    params = OmegaConf.to_container(OmegaConf.create(dict(cfg.params)), resolve=True) if cfg.params else {}
    return trainer(data, out, params, cfg.seed)


@hydra.main(version_base=None, config_path=CONFIG_PATH, config_name="pretrain")
@clean_errors
def main(cfg: DictConfig) -> None:
    params = validate(cfg, PretrainConfig)
    out = Path(params.out).absolute() if params.out else run_dir()
    metrics = pretrain(params, out)
    shown = {k: v for k, v in metrics.items() if isinstance(v, (int, float, str)) and not isinstance(v, bool)}
    print(json.dumps(shown, indent=2))
    weights = sorted(metrics["files"])
    print(f"wrote {', '.join(str(w) for w in weights)}")
    if weights:
        print(f"to ship them: cp {' '.join(str(w) for w in weights)} {WEIGHTS_DIR}/")


if __name__ == "__main__":
    main()
