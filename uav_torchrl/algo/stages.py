"""A curriculum in one ``uav-train`` run: ``train.stages`` switches config sections at given frame counts.

    train:
      stages:
        - {from_frames: 348160, env: {gate_scales: [1.0], spawn: mixed}}

trains with the run's config up to 348,160 frames, then with those ``env`` values merged over it up to
``collector.total_frames``. Stage k runs in ``<run>/stage<k>/`` as a training run of its own (its metrics,
curves and checkpoints), resumed from the previous stage's ``last.pt``, so the policy, the optimiser, the
frame counter (and with it the std schedule) and the best periodic evaluation so far carry over; a stage
writes a ``best.pt`` only when it beats the stages before it. ``<run>/checkpoints/best.pt`` is the run's
choice by its rule (the latest ``best.pt``), ``final.pt`` the last stage's.

Running the same command into the same run folder again continues where it stopped: finished stages are
skipped and a stage cut off resumes from its own ``last.pt``; with a larger ``collector.total_frames`` the
last stage continues from its ``last.pt`` to the new end. A switch cannot move once the run has passed it.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from ..params import build, deep_merge, to_dict

RESERVED = ("train", "resume", "collector", "seed")  # what a stage may not change (the run's identity and length)


def stage_plan(cfg) -> list[tuple[int, object]]:
    """``[(until_frames, TrainConfig), ...]`` of ``cfg``'s stages; a bad stage raises ``ValueError`` at once."""
    stages = list(cfg.train.stages or [])
    base = to_dict(cfg)
    base["train"]["stages"] = []
    plan, start = [], 0
    for k, stage in enumerate(stages):
        if not isinstance(stage, dict) or not isinstance(stage.get("from_frames"), int):
            raise ValueError(f"train.stages[{k}] must be a mapping with an integer from_frames, got {stage!r}")
        frames = stage["from_frames"]
        if not start < frames < cfg.collector.total_frames:
            raise ValueError(f"train.stages[{k}].from_frames={frames} must lie between the previous switch ({start}) "
                             f"and collector.total_frames={cfg.collector.total_frames}")
        bad = sorted(set(stage) & set(RESERVED))
        if bad:
            raise ValueError(f"train.stages[{k}] may not set {bad} (they belong to the whole run)")
        start = frames
    switches = [0] + [s["from_frames"] for s in stages]
    ends = switches[1:] + [cfg.collector.total_frames]
    sections: dict = {}
    for k, (begin, end) in enumerate(zip(switches, ends)):
        if k:
            sections = deep_merge(sections, {key: v for key, v in stages[k - 1].items() if key != "from_frames"})
        merged = deep_merge(base, sections)
        merged["collector"]["total_frames"] = end
        try:
            plan.append((end, build(type(cfg), merged)))
        except ValueError as exc:
            raise ValueError(f"train.stages[{k - 1}]: {exc}" if k else str(exc)) from None
    return plan


def _finished(folder: Path, until_frames: int) -> bool:
    path = folder / "summary.json"
    if not path.is_file():
        return False
    summary = json.loads(path.read_text())
    return not summary.get("interrupted", True) and summary.get("frames", 0) >= until_frames


def _copy(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp = dst.with_name(f".{dst.name}.tmp")
    shutil.copyfile(src, tmp)
    os.replace(tmp, dst)


def train_in_stages(cfg, out_dir: Path, train) -> dict:
    """``train(cfg, out_dir)`` (``algo.ppo.train``) stage by stage; returns the last stage's summary and ``stage``."""
    from ..files.atomic import atomic_write_json

    out_dir = Path(out_dir)
    resume = cfg.resume
    summary: dict = {}
    for k, (until_frames, stage_cfg) in enumerate(stage_plan(cfg)):
        folder = out_dir / f"stage{k}"
        if _finished(folder, until_frames):
            resume = str(folder / "checkpoints" / "last.pt")
            continue
        if (out_dir / f"stage{k + 1}").is_dir():
            raise ValueError(f"{folder} was trained up to a switch that train.stages now puts at {until_frames} frames: "
                             f"a switch cannot move once the run has passed it (train into a new folder)")
        if (folder / "checkpoints" / "last.pt").is_file():  # cut off before: its own last batch
            resume = str(folder / "checkpoints" / "last.pt")
        stage_cfg.resume = resume
        print(f"uav-train: stage {k} up to {stage_cfg.collector.total_frames} frames in {folder}", flush=True)
        summary = {**train(stage_cfg, folder), "stage": k}
        atomic_write_json(folder / "summary.json", summary)
        if summary.get("interrupted"):
            return summary
        resume = str(folder / "checkpoints" / "last.pt")
    folders = sorted(out_dir.glob("stage*"), key=lambda p: int(p.name[5:]))
    bests = [f / "checkpoints" / "best.pt" for f in folders if (f / "checkpoints" / "best.pt").is_file()]
    if bests:
        _copy(bests[-1], out_dir / "checkpoints" / "best.pt")
    final = folders[-1] / "checkpoints" / "final.pt"
    if final.is_file():
        _copy(final, out_dir / "checkpoints" / "final.pt")
    return summary or {"frames": cfg.collector.total_frames, "interrupted": False, "stage": len(folders) - 1}
