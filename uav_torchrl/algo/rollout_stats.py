"""Episode statistics from collector batches, and deterministic evaluation rollouts on a TorchRL env."""

from __future__ import annotations

import math

import numpy as np
import torch
from tensordict import TensorDictBase

from .evaluate import run_torchrl_rounds


def _finished(td: TensorDictBase) -> dict[str, torch.Tensor]:
    """Per finished episode: return, gates passed, completed (the env's verdict), crashed, lost."""
    nxt = td["next"]
    done = nxt["done"].squeeze(-1)
    race = nxt["race"]
    crashed = race["crashed"][done]
    return {
        "return": nxt["episode_reward"].squeeze(-1)[done],
        "gates": race["gates_passed"][done].float(),
        "completed": race["completed"][done].float(),
        "crashed": crashed.float(),
        "lost": race["lost"][done].float(),
        "lap_time_s": race["lap_time_s"][done],
    }


def episode_stats(batch: TensorDictBase) -> dict[str, float]:
    """Means over the episodes that ended in this batch (NaN when none did)."""
    ep = _finished(batch)
    n = int(ep["return"].numel())
    if n == 0:
        return {"train/episodes": 0}
    return {
        "train/episodes": n,
        "train/return": float(ep["return"].mean()),
        "train/gates": float(ep["gates"].mean()),
        "train/completion_rate": float(ep["completed"].mean()),
        "train/crash_rate": float(ep["crashed"].mean()),
        "train/lost_rate": float(ep["lost"].mean()),
    }


def eval_score(ev: dict) -> float:
    """The ``best.pt`` rule: lap completion first, then gates passed, then a faster median lap."""
    lap = 0.0 if math.isnan(ev["lap_time_s"]) else ev["lap_time_s"]
    return ev["completion_rate"] * 100 + ev["gates"] - 0.01 * lap


def evaluate_policy(env, actor, episodes: int, seed: int) -> dict[str, float]:
    """Deterministic rollouts (the distribution's mode) of ``episodes`` episodes from seeds ``seed + i``:
    the means of ``episode_stats``' entries and the median lap.

    ``env`` is one env, or a batch of N (``make_torchrl_env(num_envs=N)``): then N episodes fly at once,
    the same episodes as one env flies them in turn (``run_torchrl_episodes``).
    """
    results = [r for flown in run_torchrl_rounds(env, actor, episodes, seed) for r in flown]
    laps = [r.lap_time_s for r in results if r.completed]
    return {
        "return": float(np.mean([r.episode_return for r in results])),
        "gates": float(np.mean([r.gates_passed for r in results])),
        "completion_rate": float(np.mean([r.completed for r in results])),
        "crash_rate": float(np.mean([r.crashed for r in results])),
        "lap_time_s": float(np.median(laps)) if laps else math.nan,
    }
