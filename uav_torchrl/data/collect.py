"""Fly the baseline planner with perturbations and record LiDAR scans with the simulator's truth.

Variety per episode: a new random track (``track=random``) drawn from the episode's seed, start and gate
jitter (``env.start_jitter`` / ``env.gate_jitter``), a planner speed drawn from ``speed_range``, and action
noise (a per-episode bias plus per-step Gaussian noise). The rival drone flies too (it appears in the scans
with label 2); an episode ends at a crash (collisions with the rival included), when lost, at the env's
limits, or after ``max_episode_steps``. Every ``every``-th step's scan is recorded.

Train and val episodes take their reset seeds from disjoint ``SeedSequence`` streams of the dataset seed,
so the splits differ by episode and by random track; same seed and config give byte-identical data.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..envs.baseline import BaselinePolicy
from ..envs.batch import GateRaceBatch
from ..envs.gate_race import GateRaceEnv
from ..sim.rival import SplinePilot, baseline_path
from .scans import SPLITS, ScanWriter

SPLIT_STREAM = {"train": 0, "val": 1}


def episode_seed(seed: int, split: str, index: int) -> int:
    """The reset seed of episode ``index`` of ``split`` (disjoint streams per split)."""
    return int(np.random.SeedSequence([int(seed), SPLIT_STREAM[split], int(index)]).generate_state(1)[0])


def track_fingerprint(track) -> str:
    """A short hash of the gate centres (rounded to cm): equal tracks give equal fingerprints."""
    return hashlib.sha1(np.round(track.centres, 2).tobytes()).hexdigest()[:12]


class PerturbedBaseline(BaselinePolicy):
    """The spline planner flown at a chosen speed with action noise.

    In: ``reset(rng, speed)`` after ``env.reset()``; ``__call__()`` each step. Out: a (4,) float32 action in
    [-1, 1]: the planner's command plus a per-episode bias and per-step Gaussian noise of std ``noise``.
    """

    def __init__(self, env: GateRaceEnv, noise: float = 0.0):
        super().__init__(env)
        self.noise = float(noise)
        self.rng = np.random.default_rng(0)
        self.bias = np.zeros(4, np.float32)

    def reset(self, rng: np.random.Generator | None = None, speed: float | None = None) -> None:
        env = self.env
        self.rng = rng if rng is not None else np.random.default_rng(0)
        rp = env.rival_params if speed is None else dataclasses.replace(env.rival_params, max_speed=float(speed))
        s = env.agent_state()
        path = baseline_path(env.track, np.asarray(s.pos), s.yaw, env.params.laps, rp, first_gate=env.progress.next_gate)
        self.pilot = SplinePilot(path, rp)
        self.bias = (0.5 * self.noise * self.rng.standard_normal(4)).astype(np.float32)

    def __call__(self, obs=None) -> np.ndarray:
        action = super().__call__(obs)
        if self.noise > 0:
            action = action + self.bias + self.noise * self.rng.standard_normal(4).astype(np.float32)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def record_dataset(
    out: Path,
    env_kwargs: dict,
    seed: int,
    counts: dict[str, int],
    every: int = 2,
    max_episode_steps: int = 300,
    speed_range: tuple[float, float] = (4.0, 12.0),
    action_noise: float = 0.1,
    rival_offset_box: Sequence[Sequence[float]] | None = None,
    overwrite: bool = False,
    meta: dict | None = None,
    progress: Callable[[int, dict], None] | None = None,
    num_envs: int = 1,
) -> dict:
    """Record ``counts[split]`` scans per split into the dataset directory ``out``; return the meta dict.

    ``env_kwargs`` are ``GateRaceEnv``'s arguments (``env, track, lidar, rival, reward``). ``progress(n,
    postfix)`` is called after every recorded scan with the number just added. ``rival_offset_box``
    (``[[x_lo, x_hi], [y_lo, y_hi], [z_lo, z_hi]]``, m, in the start-yaw frame) draws the rival's start
    offset per episode, so the scans see the rival drone at every range, not only where the race puts it.
    ``num_envs``: races flown at once in one batched world (``GateRaceBatch``); each takes the next
    episode of the split when its own ends, and the scans of a step are added in race order. The same
    seed, config and ``num_envs`` give byte-identical data; ``num_envs=1`` the data of the one-env tool.
    """
    if every < 1 or max_episode_steps < 1:
        raise ValueError(f"every and max_episode_steps must be >= 1, got {every}, {max_episode_steps}")
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    lo, hi = (float(v) for v in speed_range)
    if not (0 < lo <= hi):
        raise ValueError(f"speed_range must be 0 < low <= high, got {list(speed_range)}")
    if not (math.isfinite(action_noise) and action_noise >= 0):
        raise ValueError(f"action_noise must be >= 0, got {action_noise}")
    box = check_offset_box(rival_offset_box)
    batch = GateRaceBatch(num_envs, **env_kwargs)
    races = batch.envs
    policies = [PerturbedBaseline(race, action_noise) for race in races]
    base_rival = races[0].rival_params
    rays = races[0].lidar_params.num_rays
    episodes: list[dict] = []
    start = time.perf_counter()
    steps = 0
    try:
        with ScanWriter(out, rays, counts, overwrite=overwrite) as writer:
            for split in SPLITS:
                flights: list[dict | None] = [None] * num_envs
                next_index = 0

                def begin(i: int) -> None:
                    """Race ``i`` starts the split's next episode."""
                    nonlocal next_index
                    ep_seed = episode_seed(seed, split, next_index)
                    rng = np.random.default_rng(ep_seed)
                    offset = None
                    if box is not None and base_rival.enabled:
                        offset = tuple(float(rng.uniform(lo_, hi_)) for lo_, hi_ in box)
                        races[i].rival_params = dataclasses.replace(base_rival, start_offset=offset)
                    obs, info = races[i].reset(seed=ep_seed)
                    speed = float(rng.uniform(lo, hi))
                    policies[i].reset(rng, speed)
                    flights[i] = {"episode": len(episodes), "seed": ep_seed, "speed": speed, "offset": offset,
                                  "obs": obs, "info": info, "t": 0, "scans": 0, "end": "max_steps"}
                    episodes.append({})  # filled in when it ends
                    next_index += 1

                def finish(i: int) -> None:
                    f, race = flights[i], races[i]
                    episodes[f["episode"]] = {
                        "episode": f["episode"], "split": split, "seed": f["seed"], "track": race.track.name,
                        "track_fingerprint": track_fingerprint(race.track), "speed": round(f["speed"], 3),
                        "rival_offset": None if f["offset"] is None else [round(v, 3) for v in f["offset"]],
                        "scans": f["scans"], "steps": f["t"], "end": f["end"]}
                    flights[i] = None

                for i in range(num_envs):
                    begin(i)
                while not writer.full(split):
                    for i, f in enumerate(flights):  # record, in race order
                        if f is not None and f["t"] % every == 0 and not writer.full(split):
                            s = races[i].agent_state()
                            pose = np.concatenate([np.asarray(s.pos), np.asarray(s.quat)])
                            writer.add(split, f["obs"]["lidar"]["points"], f["obs"]["lidar"]["mask"],
                                       f["info"]["truth_points"], f["info"]["truth_labels"], pose, f["episode"])
                            f["scans"] += 1
                            if progress is not None:
                                progress(1, {"split": split, "ep": f["episode"]})
                    fresh = []  # an episode at its step limit ends; the next one is recorded before it steps
                    for i, f in enumerate(flights):
                        if f is not None and f["t"] + 1 >= max_episode_steps:
                            finish(i)
                            if not writer.full(split):
                                begin(i)
                                fresh.append(i)
                    if all(f is None for f in flights):
                        break
                    flying = [i for i, f in enumerate(flights) if f is not None and i not in fresh]
                    actions = np.zeros((num_envs, 4), np.float32)
                    for i in flying:
                        actions[i] = policies[i]()
                    stepped = batch.step(actions, flying) if flying else []
                    for i, out_i in zip(flying, [o for o in stepped if o is not None]):
                        f = flights[i]
                        obs, _, term, trunc, info = out_i
                        f["obs"], f["info"], f["t"] = obs, info, f["t"] + 1
                        steps += 1
                        if term or trunc:
                            f["end"] = info.get("crash_cause") or ("lost" if info.get("lost") else "done")
                            finish(i)
                            if not writer.full(split):
                                begin(i)
                for i, f in enumerate(flights):  # the split is full: the flights in progress end here
                    if f is not None:
                        finish(i)
            info_meta = {
                "seed": int(seed),
                "every": int(every),
                "max_episode_steps": int(max_episode_steps),
                "speed_range": [lo, hi],
                "action_noise": float(action_noise),
                "rival_offset_box": None if box is None else [list(b) for b in box],
                "num_envs": int(num_envs),
                "env_steps": steps,
                "seconds": round(time.perf_counter() - start, 2),
                "episodes": episodes,
                **(meta or {}),
            }
            writer.close(info_meta)
            return {**info_meta, "counts": dict(writer.counts), "label_histogram": writer.label_histogram(), "rays": rays}
    finally:
        batch.close()


def check_offset_box(box) -> tuple[tuple[float, float], ...] | None:
    if box is None:
        return None
    try:
        rows = [tuple(float(v) for v in row) for row in box]
    except (TypeError, ValueError):
        rows = []
    if len(rows) != 3 or any(len(r) != 2 or not (math.isfinite(r[0]) and math.isfinite(r[1]) and r[0] <= r[1])
                             for r in rows):
        raise ValueError(f"rival_offset_box must be [[x_lo, x_hi], [y_lo, y_hi], [z_lo, z_hi]] with lo <= hi, "
                         f"got {box!r}")
    return tuple(rows)
