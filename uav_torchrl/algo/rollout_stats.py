"""Episode statistics from collector batches, and deterministic evaluation rollouts on a TorchRL env."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase

from .evaluate import run_torchrl_rounds, summarize

# the periodic evaluation's metrics (metrics.csv's eval/<name>): eval.json's names for the same quantities
EVAL_METRICS = ("return_mean", "gates_passed_mean", "completion_rate", "collision_rate", "lap_time_median_s")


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
    lap = ev["lap_time_median_s"]
    lap = 0.0 if lap is None or math.isnan(lap) else lap
    return ev["completion_rate"] * 100 + ev["gates_passed_mean"] - 0.01 * lap


def evaluate_policy(env, actor, episodes: int, seed: int) -> dict[str, float]:
    """Deterministic rollouts (the distribution's mode) of ``episodes`` episodes from seeds ``seed + i``:
    ``EVAL_METRICS`` of ``uav-eval``'s summary (the same rollouts and the same formulas; NaN for the median
    lap when no episode lapped).

    ``env`` is one env, or a batch of N (``make_torchrl_env(num_envs=N)``): then N episodes fly at once,
    the same episodes as one env flies them in turn (``run_torchrl_episodes``).
    """
    results = [r for flown in run_torchrl_rounds(env, actor, episodes, seed) for r in flown]
    summary = summarize(results, checkpoint="", seed=seed, baseline_is_self=False)
    return {k: math.nan if summary[k] is None else float(summary[k]) for k in EVAL_METRICS}
