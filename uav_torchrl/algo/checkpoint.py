"""Training checkpoints: model, optimizer, counters, std schedule and config in one atomic file."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import torch

from ..logging.files import atomic_write_bytes

FORMAT = "uav-torchrl-ppo-v1"


def save_checkpoint(path: str | Path, *, actor, critic, optimizer, frames: int, batches: int, config: dict,
                    eval_summary: dict | None = None, extra: dict | None = None) -> Path:
    """Write the checkpoint atomically (a crash leaves the previous file intact)."""
    state = {
        "format": FORMAT,
        "actor": actor.state_dict(),
        "critic": critic.state_dict(),
        "optimizer": optimizer.state_dict() if optimizer is not None else None,
        "frames": frames,
        "batches": batches,
        "config": config,
        "eval": eval_summary,
        "extra": extra or {},
        "torch_rng": torch.get_rng_state(),
    }
    buf = io.BytesIO()
    torch.save(state, buf)
    return atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint written by ``save_checkpoint``; clear errors for a missing or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {str(path)!r} does not exist")
    state = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{str(path)!r} is not a uav-torchrl PPO checkpoint (format {FORMAT})")
    return state


def load_policy(path: str | Path):
    """The trained actor and critic of a checkpoint (eval mode), and the run config it was trained with."""
    from ..models.policy import ModelParams, make_actor_critic
    from ..params import build

    state = load_checkpoint(path)
    config = state["config"]
    scale = next(v for k, v in state["actor"].items() if k.endswith("head.scale"))
    actor, critic = make_actor_critic(int(scale.numel()), build(ModelParams, config["model"], "model"))
    actor.load_state_dict(state["actor"])
    critic.load_state_dict(state["critic"])
    return actor.eval(), critic.eval(), config


def load_actor(path: str | Path):
    """The trained actor of a checkpoint, and the run config it was trained with."""
    actor, _, config = load_policy(path)
    return actor, config
