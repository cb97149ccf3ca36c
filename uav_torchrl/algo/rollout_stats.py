"""Episode statistics from collector batches, and deterministic evaluation rollouts on a TorchRL env."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type


def _finished(td: TensorDictBase) -> dict[str, torch.Tensor]:
    """Per finished episode: return, gates passed, completed (the env's verdict), crashed."""
    nxt = td["next"]
    done = nxt["done"].squeeze(-1)
    race = nxt["race"]
    crashed = race["crashed"][done]
    return {
        "return": nxt["episode_reward"].squeeze(-1)[done],
        "gates": race["gates_passed"][done].float(),
        "completed": race["completed"][done].float(),
        "crashed": crashed.float(),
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
    }


def eval_score(ev: dict) -> float:
    """The ``best.pt`` rule: lap completion first, then gates passed, then a faster median lap."""
    lap = 0.0 if math.isnan(ev["lap_time_s"]) else ev["lap_time_s"]
    return ev["completion_rate"] * 100 + ev["gates"] - 0.01 * lap


def evaluate_policy(env, actor, episodes: int, seed: int) -> dict[str, float]:
    """Deterministic rollouts (the distribution's mode) of ``episodes`` episodes from seeds ``seed + i``."""
    rows = []
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for i in range(episodes):
            env.set_seed(seed + i)
            td = env.rollout(100_000, actor, break_when_any_done=True)
            rows.append(_finished(td[-1:]))
    cat = {k: torch.cat([r[k] for r in rows]) for k in rows[0]}
    laps = cat["lap_time_s"][cat["completed"].bool()]
    return {
        "return": float(cat["return"].mean()),
        "gates": float(cat["gates"].mean()),
        "completion_rate": float(cat["completed"].mean()),
        "crash_rate": float(cat["crashed"].mean()),
        "lap_time_s": float(laps.median()) if laps.numel() else math.nan,
    }
