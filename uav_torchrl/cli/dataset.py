"""``uav-dataset``: record a scan dataset for pretraining (segmentation, denoising) from the simulator.

    uav-dataset seed=0 train_scans=3000 val_scans=600 out=data/scans
    uav-dataset seed=0 train_scans=3000 val_scans=600 out=data/scans num_envs=16   # 16 races at once

Flies the baseline planner with perturbations (random tracks, start/gate jitter, speeds, action noise;
see ``uav_torchrl/data/collect.py``) and writes ``train/``, ``val/`` and ``meta.json`` (format:
``uav_torchrl/data/scans.py``). The dataset appears under its name only once complete.
"""

from __future__ import annotations

import time
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from .app import CONFIG_PATH, clean_errors, run_dir
from .schema import DatasetConfig, validate


def make_dataset(cfg: DatasetConfig, out: Path, config: dict | None = None) -> dict:
    """Record the dataset described by ``cfg`` into ``out``; returns its meta dict."""
    from ..data.collect import record_dataset  # torch and the simulator load after the config is known good

    env_kwargs = {"env": cfg.env, "track": cfg.track, "lidar": cfg.lidar, "rival": cfg.rival, "reward": cfg.reward,
                  "obstacles": cfg.obstacles}
    counts = {"train": cfg.train_scans, "val": cfg.val_scans}
    bar = tqdm(total=sum(counts.values()), desc="scans", unit="scan")
    start = time.perf_counter()

    def progress(n: int, postfix: dict) -> None:
        bar.update(n)
        if bar.n % 50 == 0:
            bar.set_postfix(**postfix, scans_s=f"{bar.n / (time.perf_counter() - start):.0f}")

    try:
        return record_dataset(
            out, env_kwargs, cfg.seed, counts, every=cfg.every, max_episode_steps=cfg.max_episode_steps,
            speed_range=tuple(cfg.speed_range), action_noise=cfg.action_noise,
            rival_offset_box=cfg.rival_offset_box, overwrite=cfg.overwrite,
            meta={"config": config or {}}, progress=progress, num_envs=cfg.num_envs,
        )
    finally:
        bar.close()


@hydra.main(version_base=None, config_path=CONFIG_PATH, config_name="dataset")
@clean_errors
def main(cfg: DictConfig) -> None:
    params = validate(cfg, DatasetConfig)
    out = Path(params.out).absolute() if params.out else run_dir() / "dataset"
    try:
        meta = make_dataset(params, out, OmegaConf.to_container(cfg, resolve=True))
    except FileExistsError as exc:
        raise ValueError(str(exc)) from None
    hist = meta["label_histogram"]["train"]
    print(f"wrote {out}: {meta['counts']} scans of {meta['rays']} rays from {len(meta['episodes'])} episodes "
          f"in {meta['seconds']:.1f} s; train labels {hist}")


if __name__ == "__main__":
    main()
