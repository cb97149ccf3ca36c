"""Evaluation rollouts on the Gymnasium env and their summary (the fields of ``eval.json``)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from ..envs.gate_race import GateRaceEnv
from ..sim.track import Track


class Policy(Protocol):
    """``reset()`` after each ``env.reset``; ``__call__(obs) -> action (4,)``."""

    def reset(self) -> None: ...

    def __call__(self, obs) -> np.ndarray: ...


@dataclass
class EpisodeResult:
    """What one evaluation episode did; ``path`` and ``rival_path`` are (T, 3) world positions."""

    seed: int
    steps: int
    sim_time_s: float
    episode_return: float
    gates_passed: int
    completed: bool
    crashed: bool
    crash_cause: str
    lost: bool
    truncated: bool
    lap_time_s: float  # first lap, NaN when no lap was completed
    rival_lap_time_s: float  # the rival's first lap in the same episode (flown alone on its track if the episode ended first), NaN if none
    path: np.ndarray = field(repr=False)
    rival_path: np.ndarray = field(repr=False)
    track: Track = field(repr=False, default=None)

    def to_json(self) -> dict:
        out = {k: v for k, v in self.__dict__.items() if k not in ("path", "rival_path", "track")}
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in out.items()}


def run_episode(env: GateRaceEnv, policy: Policy, seed: int, on_step: Callable[[dict], None] | None = None) -> EpisodeResult:
    """Roll out one episode from ``env.reset(seed=seed)``; ``on_step(info)`` is called after every step, with
    the step's ``obs`` and ``action`` added to ``info`` (for recorders)."""
    obs, info = env.reset(seed=seed)
    policy.reset()
    no_rival = np.full(3, np.nan)
    path, rival_path = [info["position"]], [info.get("rival_position", no_rival)]
    total, steps = 0.0, 0
    lap_time = math.nan
    while True:
        action = policy(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        steps += 1
        path.append(info["position"])
        rival_path.append(info.get("rival_position", no_rival))
        if math.isnan(lap_time) and "lap_time_s" in info:
            lap_time = info["lap_time_s"]
        if on_step is not None:
            info["obs"], info["action"] = obs, action
            on_step(info)
        if terminated or truncated:
            break
    unwrapped = env.unwrapped
    return EpisodeResult(
        seed=seed,
        steps=steps,
        sim_time_s=float(info["sim_time_s"]),
        episode_return=float(total),
        gates_passed=int(info["gates_passed"]),
        completed=bool(info["completed"]),
        crashed=bool(info["crashed"]),
        crash_cause=str(info["crash_cause"]),
        lost=bool(info["lost"]),
        truncated=bool(truncated),
        lap_time_s=float(lap_time),
        rival_lap_time_s=unwrapped.rival_reference_lap(),
        path=np.asarray(path),
        rival_path=np.asarray(rival_path),
        track=unwrapped.track,
    )


def run_torchrl_episode(env, actor, seed: int, on_step: Callable[[], None] | None = None,
                        on_rollout: Callable[[object], None] | None = None) -> EpisodeResult:
    """One deterministic episode of a TorchRL actor on a ``make_torchrl_env`` env (+ its transforms).

    ``on_step()`` is called after every step but the last (TorchRL's rollout callback), ``on_rollout(td)``
    with the whole rollout once it is done (recorders read both)."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    env.set_seed(seed)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        callback = (lambda _env, _td: on_step()) if on_step is not None else None
        td = env.rollout(1_000_000, actor, callback=callback, break_when_any_done=True)
    if on_rollout is not None:
        on_rollout(td)
    race = td["next", "race"]
    last = td[-1]["next"]
    laps = race["lap_time_s"][~torch.isnan(race["lap_time_s"])]
    rival_laps = race["rival_lap_time_s"][~torch.isnan(race["rival_lap_time_s"])]
    crashed = bool(last["race", "crashed"])
    unwrapped = env.base_env.races[0]  # the GateRaceEnv under the native TorchRL env
    cause = unwrapped.crash_cause if crashed else ""
    return EpisodeResult(
        seed=seed,
        steps=int(td.shape[0]),
        sim_time_s=float(last["race", "sim_time_s"]),
        episode_return=float(last["episode_reward"]),
        gates_passed=int(last["race", "gates_passed"]),
        completed=bool(last["race", "completed"]),
        crashed=crashed,
        crash_cause=cause,
        lost=bool(last["race", "lost"]),
        truncated=bool(last["truncated"]),
        lap_time_s=float(laps[0]) if laps.numel() else math.nan,
        rival_lap_time_s=float(rival_laps[0]) if rival_laps.numel() else unwrapped.rival_reference_lap(),
        path=race["position"].numpy(),
        rival_path=race["rival_position"].numpy(),
        track=unwrapped.track,
    )


def _median(values) -> float | None:
    vals = [v for v in values if not math.isnan(v)]
    return float(np.median(vals)) if vals else None


def summarize(results: list[EpisodeResult], checkpoint: str, seed: int, baseline_is_self: bool) -> dict:
    """The ``eval.json`` summary. ``baseline_is_self``: the policy is the baseline (its own laps are the reference)."""
    n = len(results)
    baseline = [r.lap_time_s if baseline_is_self else r.rival_lap_time_s for r in results]
    lap = _median(r.lap_time_s for r in results if r.completed)
    base = _median(baseline)
    return {
        "episodes": n,
        "completion_rate": sum(r.completed for r in results) / n,
        "gates_passed_mean": float(np.mean([r.gates_passed for r in results])),
        "collision_rate": sum(r.crashed for r in results) / n,
        "collisions_by_cause": {c: sum(r.crash_cause == c for r in results) for c in ("gate", "ground", "drone")},
        "lost_rate": sum(r.lost for r in results) / n,
        "lap_time_median_s": lap,
        "baseline_lap_time_median_s": base,
        "lap_time_ratio_to_baseline": (lap / base) if lap and base else None,
        "return_mean": float(np.mean([r.episode_return for r in results])),
        "seed": seed,
        "checkpoint": checkpoint,
        "evaluated_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "per_episode": [r.to_json() for r in results],
    }
