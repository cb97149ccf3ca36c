"""Training checkpoints: model, optimizer, counters, std schedule and config in one atomic file.

Loading never runs code from the file: checkpoints are read with ``torch.load(weights_only=True)``, which
rebuilds tensors and plain containers (dict, list, tuple, str, int, float, bool, None) and refuses every
other pickled global (a callable, a class) before anything is constructed. ``save_checkpoint`` turns numpy
values into those plain types first, so what it writes always loads that way.
"""

from __future__ import annotations

import hashlib
import io
import pickle
import warnings
import zipfile
from pathlib import Path
from typing import Any

import torch

from ..files.atomic import atomic_write_bytes

FORMAT = "uav-torchrl-ppo-v1"


def shipped_weights_digests(names=None) -> dict[str, str]:
    """SHA-256 (first 16 hex digits) of each file in ``transforms/weights/`` (or of those in ``names``).

    A chain or encoder built with ``pretrained`` reads those files, so a checkpoint records what they
    held at training time: retrained weights would silently give the policy other features.
    """
    from transforms import WEIGHTS_DIR

    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()[:16] for p in sorted(WEIGHTS_DIR.glob("*.pt"))
            if names is None or p.name in names}


def weights_mismatches(state: dict, now: dict[str, str] | None = None) -> list[str]:
    """One message per shipped weights file that differs from the one the checkpoint was trained with.

    Weights the checkpoint was re-evaluated with after training (``record_weights_validation``) count
    as its own: they raise no message. ``now``: the current ``shipped_weights_digests()``, if the caller
    already has them (hashed here otherwise).
    """
    recorded = state.get("weights")
    if not recorded:  # a checkpoint from before the digests were recorded
        return []
    now = shipped_weights_digests() if now is None else now
    # a validation covers the files the checkpoint reads (a new file beside them changes nothing it computes)
    if any(all(entry["weights"].get(name) == now.get(name) for name in recorded)
           for entry in state.get("weights_validated", [])):
        return []
    return [f"transforms/weights/{name} is {now.get(name, 'missing')}, but this checkpoint was trained with "
            f"{digest}: the pretrained chain and encoder now compute other features than in training "
            f"(restore the file from git history or retrain)" for name, digest in recorded.items()
            if now.get(name) != digest]


VALIDATION_KEYS = ("episodes", "completion_rate", "collision_rate", "lap_time_median_s", "baseline_lap_time_median_s",
                   "track", "seed", "evaluated_at")


def record_weights_validation(checkpoint: str | Path, eval_json: str | Path) -> dict:
    """Record in ``checkpoint`` that it was re-evaluated with the current ``transforms/weights``.

    For shipped weights retrained after the policy (e.g. a better segmentation net): ``eval_json`` is a
    ``uav-eval`` of this checkpoint with the current files (its ``weights_mismatch`` names them). The entry
    (the digests, the evaluation's numbers and the file it came from) is appended to
    ``state["weights_validated"]``; ``state["weights"]``, what it was trained with, is kept. Rewritten
    atomically; returns the entry. The numbers are the caller's to judge: this only records them.
    """
    import json

    checkpoint = Path(checkpoint)
    summary = json.loads(Path(eval_json).read_text())
    if Path(summary.get("checkpoint", "")).name != checkpoint.name:
        raise ValueError(f"{eval_json} evaluates {summary.get('checkpoint')!r}, not {str(checkpoint)!r}")
    if not summary.get("weights_mismatch"):
        raise ValueError(f"{eval_json} lists no changed weights: {checkpoint} already loads them as its own")
    now = shipped_weights_digests()
    if summary.get("weights") != now:
        raise ValueError(f"{eval_json} was evaluated with weights {summary.get('weights')}, not the current "
                         f"{now}: evaluate again")
    state = load_checkpoint(checkpoint)
    entry = {"weights": now, "eval": {k: summary.get(k) for k in VALIDATION_KEYS}, "eval_file": str(eval_json)}
    state["weights_validated"] = [*state.get("weights_validated", []), entry]
    _write_state(checkpoint, state)
    return entry


def plain_state(value: Any) -> Any:
    """``value`` with numpy scalars and arrays as Python numbers and lists, tuples kept: what
    ``torch.load(weights_only=True)`` rebuilds. Anything else that is not a tensor or a plain container
    raises ``TypeError`` naming its type (it would make the checkpoint unloadable)."""
    import numpy as np

    if isinstance(value, (np.generic, np.ndarray)):  # before float: np.float64 is a float subclass
        return value.tolist()
    if isinstance(value, torch.Tensor) or value is None or type(value) in (bool, int, float, str):
        return value
    if isinstance(value, dict):
        return {plain_state(k): plain_state(v) for k, v in value.items()}
    if type(value) in (list, tuple):
        return type(value)(plain_state(v) for v in value)
    raise TypeError(f"a checkpoint holds tensors and plain Python values only, got {type(value).__name__}: {value!r}")


def _write_state(path: str | Path, state: dict) -> Path:
    """``torch.save`` of a checkpoint's state, written atomically (a crash leaves the previous file)."""
    buf = io.BytesIO()
    torch.save(plain_state(state), buf)
    return atomic_write_bytes(path, buf.getvalue())


def save_checkpoint(path: str | Path, *, actor, critic, optimizer, frames: int, batches: int, config: dict,
                    eval_summary: dict | None = None, extra: dict | None = None,
                    weights: dict[str, str] | None = None) -> Path:
    """Write the checkpoint atomically (a crash leaves the previous file intact).

    ``weights``: the ``shipped_weights_digests()`` the run's chain was built from (taken now if ``None``).
    """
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
        "weights": shipped_weights_digests() if weights is None else weights,
        "torch_rng": torch.get_rng_state(),
    }
    return _write_state(path, state)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint written by ``save_checkpoint``; clear errors for a missing or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {str(path)!r} does not exist")
    state = safe_torch_load(path, what="uav-torchrl PPO checkpoint")
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise ValueError(f"{str(path)!r} is not a uav-torchrl PPO checkpoint: format {found!r}, expected {FORMAT!r}")
    return state


def safe_torch_load(path: str | Path, what: str) -> Any:
    """``torch.load(path, weights_only=True)`` on the CPU, with a one-line ``ValueError`` naming the file
    for anything that is not a readable torch file of tensors and plain values (random bytes, a truncated
    write, a pickle that asks for a callable or a class: such a global is refused, never imported or run)."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, zipfile.BadZipFile, ValueError, KeyError,
            TypeError) as exc:
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()] or [type(exc).__name__]
        # torch's refusal of a pickled global spans many lines; the one naming the global is what matters
        reason = next((line.split("WeightsUnpickler error: ")[-1].split(" was not an allowed global")[0] + " (refused)"
                       for line in lines if "Unsupported global" in line), lines[0])
        raise ValueError(f"{str(path)!r} cannot be loaded as a {what} (only tensors and plain values are read, "
                         f"nothing in the file runs): {reason}") from None


def load_policy(path: str | Path):
    """The trained actor and critic of a checkpoint (eval mode), and the run config it was trained with."""
    return policy_from_state(load_checked(path)[0])


def load_checked(path: str | Path, now: dict[str, str] | None = None) -> tuple[dict[str, Any], list[str]]:
    """The checkpoint, and one message per shipped weights file changed since it was trained (each warned);
    ``now`` as in ``weights_mismatches``."""
    state = load_checkpoint(path)
    mismatches = weights_mismatches(state, now)
    for message in mismatches:
        warnings.warn(f"{path}: {message}", stacklevel=3)
    return state, mismatches


def policy_from_state(state: dict[str, Any]):
    """The actor and critic (eval mode) and the run config of a checkpoint read by ``load_checkpoint``."""
    from ..models.config import ModelParams
    from ..models.policy import make_actor_critic
    from ..params import build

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
