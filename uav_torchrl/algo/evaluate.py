"""Evaluation rollouts (the Gymnasium env with a planner, the TorchRL env with an actor, one env or a batch) and
their summary (the fields of ``eval.json``)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from ..envs.gate_race import GateRaceEnv
from ..sim.track import Track
from .intervals import wilson_interval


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
    obstacles: tuple = field(repr=False, default=())  # the episode's layout (sim/obstacles.py)

    def to_json(self) -> dict:
        out = {k: v for k, v in self.__dict__.items() if k not in ("path", "rival_path", "track", "obstacles")}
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
        obstacles=unwrapped.obstacles,
    )


def run_torchrl_episodes(env, actor, seed: int, count: int | None = None, max_steps: int = 1_000_000,
                         on_step: Callable[[], None] | None = None,
                         on_rollout: Callable[[object], None] | None = None) -> list[EpisodeResult]:
    """Deterministic episodes of a TorchRL actor on a ``make_torchrl_env`` env (+ its transforms), from one reset.

    ``env`` is one env (one episode, seed ``seed``) or a batch of N (``num_envs=N``): env ``i`` flies from
    seed ``seed + i``, i.e. the episode one env flies from that seed; the first ``count`` (default N)
    are returned. An env whose episode ended keeps stepping, unreset, until the last counted one ends;
    only its first episode counts. ``on_step()`` is called after every step, ``on_rollout(td)`` with each
    counted episode's steps (the rows ``env.rollout`` gives) once they are all done: recorders read both.
    """
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

    n = env.batch_size.numel()  # 1 for an unbatched env (batch size ())
    count = n if count is None else count
    if not 1 <= count <= n:
        raise ValueError(f"count must be in [1, {n}] (the env's batch), got {count}")
    races = env.base_env.races
    rows = lambda value: value.reshape(n, *value.shape[len(env.batch_size):])  # noqa: E731
    steps, paths, rival_paths = [0] * n, [[] for _ in range(n)], [[] for _ in range(n)]
    laps, rival_laps = [math.nan] * n, [math.nan] * n
    kept = [[] for _ in range(n)] if on_rollout is not None else None
    results: list[EpisodeResult | None] = [None] * n
    env.set_seed(seed)
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(max_steps):
            td = env.step(actor(td))
            nxt, race = td["next"], td["next", "race"]
            done = rows(nxt["done"]).reshape(n).tolist()
            pos, rival_pos = rows(race["position"]).numpy(), rows(race["rival_position"]).numpy()
            lap, rival_lap = rows(race["lap_time_s"]).reshape(n).tolist(), rows(race["rival_lap_time_s"]).reshape(n).tolist()
            for i in range(count):
                if results[i] is not None:
                    continue
                steps[i] += 1
                paths[i].append(pos[i])
                rival_paths[i].append(rival_pos[i])
                laps[i] = lap[i] if math.isnan(laps[i]) else laps[i]
                rival_laps[i] = rival_lap[i] if math.isnan(rival_laps[i]) else rival_laps[i]
                if kept is not None:
                    kept[i].append(td[i].clone() if env.batch_size else td.clone())
                if done[i]:
                    results[i] = _episode_result(races[i], seed + i, steps[i], nxt[i] if env.batch_size else nxt,
                                                 laps[i], rival_laps[i], paths[i], rival_paths[i])
            if on_step is not None:
                on_step()
            if all(r is not None for r in results[:count]):
                break
            td = step_mdp(td)
    if not all(r is not None for r in results[:count]):
        raise RuntimeError(f"evaluation: {sum(r is None for r in results[:count])} of {count} episodes did not end "
                           f"within {max_steps} steps")
    if on_rollout is not None:
        for i in range(count):
            on_rollout(torch.stack(kept[i]))
    return results[:count]


def run_torchrl_rounds(env, actor, episodes: int, seed: int):
    """``episodes`` deterministic episodes from seeds ``seed, seed + 1, ...``, flown as many at a time as
    ``env`` holds (``run_torchrl_episodes``); yields each round's results."""
    batch = env.batch_size.numel()
    for start in range(0, episodes, batch):
        yield run_torchrl_episodes(env, actor, seed + start, min(batch, episodes - start))


def _episode_result(race: GateRaceEnv, seed: int, steps: int, last, lap: float, rival_lap: float, path: list,
                    rival_path: list) -> EpisodeResult:
    """An ``EpisodeResult`` from the ``("next", ...)`` entries of an episode's last step, read when it ends."""
    crashed = bool(last["race", "crashed"])
    return EpisodeResult(
        seed=seed,
        steps=steps,
        sim_time_s=float(last["race", "sim_time_s"]),
        episode_return=float(last["episode_reward"]),
        gates_passed=int(last["race", "gates_passed"]),
        completed=bool(last["race", "completed"]),
        crashed=crashed,
        crash_cause=race.crash_cause if crashed else "",
        lost=bool(last["race", "lost"]),
        truncated=bool(last["truncated"]),
        lap_time_s=float(lap),
        rival_lap_time_s=float(rival_lap) if not math.isnan(rival_lap) else race.rival_reference_lap(),
        path=np.asarray(path),
        rival_path=np.asarray(rival_path),
        track=race.track,
        obstacles=race.obstacles,
    )


def _median(values) -> float | None:
    vals = [v for v in values if not math.isnan(v)]
    return float(np.median(vals)) if vals else None


def summarize(results: list[EpisodeResult], checkpoint: str, seed: int, baseline_is_self: bool) -> dict:
    """The ``eval.json`` summary. ``baseline_is_self``: the policy is the baseline (its own laps are the reference)."""
    n, laps = len(results), sum(r.completed for r in results)
    baseline = [r.lap_time_s if baseline_is_self else r.rival_lap_time_s for r in results]
    lap = _median(r.lap_time_s for r in results if r.completed)
    base = _median(baseline)
    return {
        "episodes": n,
        "completion_rate": laps / n,
        "completion_rate_ci95": list(wilson_interval(laps, n)),
        "gates_passed_mean": float(np.mean([r.gates_passed for r in results])),
        "collision_rate": sum(r.crashed for r in results) / n,
        "collisions_by_cause": {c: sum(r.crash_cause == c for r in results) for c in ("gate", "ground", "drone", "obstacle")},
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
