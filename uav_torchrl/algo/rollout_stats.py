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


def evaluate_policy(env, actor, episodes: int, seed: int, max_steps: int = 100_000) -> dict[str, float]:
    """Deterministic rollouts (the distribution's mode) of ``episodes`` episodes from seeds ``seed + i``.

    ``env`` is one env, or a batch of N (``make_torchrl_env(num_envs=N)``): then N episodes fly at once,
    env ``i`` of round ``r`` from seed ``seed + r * N + i``, i.e. the same episodes as one env flies them in
    turn. An env whose episode ended keeps stepping (unreset) until the round's last one ends; only its
    first episode counts.
    """
    rows = []
    batch = env.batch_size.numel() if env.batch_size else 0
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        if not batch:
            for i in range(episodes):
                env.set_seed(seed + i)
                td = env.rollout(max_steps, actor, break_when_any_done=True)
                rows.append(_finished(td[-1:]))
        for start in range(0, episodes if batch else 0, max(batch, 1)):
            env.set_seed(seed + start)
            rows.append(_first_episodes(env, actor, min(batch, episodes - start), max_steps))
    cat = {k: torch.cat([r[k] for r in rows]) for k in rows[0]}
    laps = cat["lap_time_s"][cat["completed"].bool()]
    return {
        "return": float(cat["return"].mean()),
        "gates": float(cat["gates"].mean()),
        "completion_rate": float(cat["completed"].mean()),
        "crash_rate": float(cat["crashed"].mean()),
        "lap_time_s": float(laps.median()) if laps.numel() else math.nan,
    }


def _first_episodes(env, actor, count: int, max_steps: int) -> dict[str, torch.Tensor]:
    """Each env's first finished episode (``_finished``'s entries) of a batched env from one reset; the
    first ``count`` envs."""
    from torchrl.envs.utils import step_mdp

    td = env.reset()
    n = env.batch_size.numel()
    ended = torch.zeros(n, dtype=torch.bool)
    last = None
    for _ in range(max_steps):
        td = env.step(actor(td))
        done = td["next", "done"].reshape(n)
        fresh = done & ~ended
        if fresh.any():
            ended_now = _finished(td[fresh])
            if last is None:
                last = {k: torch.full((n,), math.nan) for k in ended_now}
            for k, v in ended_now.items():
                last[k][fresh] = v.float().reshape(-1)
            ended |= fresh
        if ended[:count].all():
            break
        td = step_mdp(td)
    if last is None or not ended[:count].all():
        raise RuntimeError(f"evaluation: {int((~ended[:count]).sum())} of {count} episodes did not end within "
                           f"{max_steps} steps")
    out = {k: v[:count] for k, v in last.items()}
    out["completed"] = out["completed"].float()
    return out
