"""A run folder that already holds a run: the same ``uav-train`` command again continues it.

``continuation(cfg, folder)`` reads ``<folder>/checkpoints/last.pt`` (when there is one and ``resume`` is not
set) and compares the config it was trained with to ``cfg``, ``resume`` and ``collector.total_frames``
aside:

- the same config, fewer frames than ``collector.total_frames``: continue from it (what
  ``resume=<folder>/checkpoints/last.pt`` does; a larger ``total_frames`` extends a finished run);
- the same config, nothing left to train: the run is finished, nothing is written;
- another config: refused with a one-line error naming the keys that differ, before anything in the
  folder is written (``cli.train.ContinueRunFolder`` checks it before Hydra writes ``.hydra/``), since
  starting over would replace the run's checkpoints. An explicit ``resume=`` is the way to continue a run
  with a changed config.

A staged run (``train.stages``) continues by its own rules (``algo/stages.py``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..params import to_dict

IGNORED = ("resume", "collector.total_frames")  # what may differ from the run's config when it continues


@dataclass
class Continuation:
    """What to do in a run folder: ``resume`` (a ``last.pt`` to continue from, or None to start a run) and
    ``finished`` (True: the folder's run already has ``collector.total_frames`` frames)."""

    resume: str | None
    frames: int = 0
    finished: bool = False


def config_differences(ours: object, theirs: object, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two nested config dicts (a key in only one of them counts)."""
    if isinstance(ours, dict) and isinstance(theirs, dict):
        out: list[str] = []
        for key in sorted(set(ours) | set(theirs), key=str):
            name = f"{prefix}.{key}" if prefix else str(key)
            if key not in ours or key not in theirs:
                out.append(name)
            else:
                out += config_differences(ours[key], theirs[key], name)
        return out
    return [] if ours == theirs else [prefix]


def continuation(cfg, folder: str | Path) -> Continuation:
    """How ``uav-train`` with ``cfg`` (a ``TrainConfig``) treats ``folder``; ``ValueError`` if it holds another run."""
    last = Path(folder) / "checkpoints" / "last.pt"
    if cfg.resume or cfg.train.stages or not last.is_file():
        return Continuation(resume=cfg.resume)
    from .checkpoint import load_checkpoint  # torch: only where the folder holds a run

    state = load_checkpoint(last)
    differ = [k for k in config_differences(to_dict(cfg), state.get("config") or {}) if k not in IGNORED]
    if differ:
        shown = ", ".join(differ[:6]) + (f" and {len(differ) - 6} more" if len(differ) > 6 else "")
        raise ValueError(
            f"run folder {folder} holds another run ({last}, {state['frames']} frames) whose config differs in "
            f"{shown}; choose another hydra.run.dir, or resume={last} to continue that run with this config")
    frames = int(state["frames"])
    return Continuation(resume=str(last), frames=frames, finished=frames >= cfg.collector.total_frames)
