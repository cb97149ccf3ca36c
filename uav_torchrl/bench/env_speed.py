"""Env speed: steps/s with random actions and auto-resets, reset time, the TorchRL wrapper, and the raw
PyBullet floor (the same stepSimulation calls and one rayTestBatch of the same rays per step) measured
in the same process, so the env's overhead is reported as a ratio."""

from __future__ import annotations

import statistics
import time
from typing import Callable

import numpy as np
import pybullet as pb

from ..envs.gate_race import GateRaceEnv


def median_time(fn: Callable[[], None], repeats: int) -> float:
    """Median wall time (s) of ``repeats`` calls of ``fn``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def env_steps(env: GateRaceEnv, steps: int, seed: int) -> Callable[[], None]:
    """Random actions, resetting whenever an episode ends."""

    def run() -> None:
        rng = np.random.default_rng(seed)
        env.reset(seed=seed)
        actions = rng.uniform(-1, 1, (steps, 4)).astype(np.float32)
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()

    return run


def raw_floor(world, steps: int) -> Callable[[], None]:
    """Only PyBullet: ``substeps`` stepSimulation calls and one rayTestBatch of every env's rays per step
    (chunked as ``RaceWorld.cast`` chunks them), on a ``RaceWorld`` of any number of envs; inside
    ``pybullet_rays.switched_off()`` the hits are read from ``pybullet.rayTestBatch``'s tuples."""
    from ..sim.ray_batch import cast_segments

    client, substeps = world.client, world.params.substeps
    start, end = world.ray_segments(np.arange(world.num_envs))

    def run() -> None:
        for _ in range(steps):
            for _ in range(substeps):
                pb.stepSimulation(physicsClientId=client)
            cast_segments(client, start, end)

    return run


def torchrl_steps(cfg: dict, steps: int, seed: int, backend: str):
    from ..envs.torchrl_env import make_torchrl_env

    env = make_torchrl_env(cfg, backend=backend)
    env.set_seed(seed)

    def run() -> None:
        env.rollout(steps, break_when_any_done=False)

    return run, env


def bench_env(cfg: dict, steps: int, resets: int, repeats: int, seed: int = 0) -> list[dict]:
    """Rows for ``uav-bench``: env steps/s, raw floor, their ratio, reset time, TorchRL wrapper steps/s."""
    from ..envs.torchrl_env import make_gym_env

    env = make_gym_env(cfg)
    env.reset(seed=seed)  # builds and caches the rival's flight, so it is not timed
    env_s = median_time(env_steps(env, steps, seed), repeats) / steps
    env.reset(seed=0)
    floor_s = median_time(raw_floor(env.world.world, steps), repeats) / steps
    reset_s = median_time(lambda: [env.reset() for _ in range(resets)], repeats) / resets
    rays = env.lidar_params.num_rays
    rival = "off" if env.rival is None else ("replayed" if env.rival.replays else "live")
    env.close()
    torchrl_s = {}
    for backend in ("native", "gym"):
        run, trl_env = torchrl_steps(cfg, steps, seed, backend)
        torchrl_s[backend] = median_time(run, repeats) / steps
        trl_env.close()
    return [
        {"name": "env step (random actions, auto-reset)", "median": 1.0 / env_s, "unit": "steps/s",
         "notes": f"{rays} rays, rival {rival}, one process"},
        {"name": "raw PyBullet floor", "median": 1.0 / floor_s, "unit": "steps/s",
         "notes": "same stepSimulation calls + one rayTestBatch per step"},
        {"name": "env / floor time ratio", "median": env_s / floor_s, "unit": "x", "notes": "target <= 2"},
        {"name": "env reset", "median": reset_s * 1e3, "unit": "ms", "notes": "target <= 2 ms"},
        {"name": "TorchRL env step, native EnvBase (default)", "median": 1.0 / torchrl_s["native"], "unit": "steps/s",
         "notes": "env.rollout, random policy, StepCounter + RewardSum"},
        {"name": "TorchRL env step, GymWrapper", "median": 1.0 / torchrl_s["gym"], "unit": "steps/s",
         "notes": "same, + rename/cast transforms and info reader"},
        {"name": "TorchRL native / gym-env time ratio", "median": torchrl_s["native"] / env_s, "unit": "x", "notes": ""},
    ]
