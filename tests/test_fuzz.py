"""Fuzzing: 1e5 env steps of random, bang-bang and out-of-range actions, wind and rival on, over three
tracks, through the Gymnasium env and the batched TorchRL env: no exception, no non-finite value.

Slow-marked (``make test-all``); its measured figure is in docs/reliability.md.
"""

import numpy as np
import pytest
import torch

from uav_torchrl.envs.gate_race import GateRaceEnv
from uav_torchrl.envs.torchrl_env import make_torchrl_env

TRACKS = ("soccer_easy", "soccer_medium", "random")
STEPS_PER_API = 50_000
WIND = {"world": {"wind": {"enabled": True, "steady": [2.0, -1.0, 0.0], "gust_sigma": 2.0}}}


def fuzz_actions(rng: np.random.Generator, shape: tuple) -> np.ndarray:
    """A third each, drawn per call: uniform in [-1, 1], bang-bang (+-1), out of range (up to +-50)."""
    kind = rng.integers(3)
    if kind == 0:
        return rng.uniform(-1, 1, shape).astype(np.float32)
    if kind == 1:
        return rng.choice([-1.0, 1.0], shape).astype(np.float32)
    return rng.uniform(-50, 50, shape).astype(np.float32)


def finite_tree(value) -> bool:
    if isinstance(value, dict):
        return all(finite_tree(v) for v in value.values())
    arr = np.asarray(value)
    return not np.issubdtype(arr.dtype, np.floating) or bool(np.isfinite(arr).all())


@pytest.mark.slow
def test_gymnasium_env_survives_fuzzed_actions():
    rng = np.random.default_rng(0)
    steps, episodes = 0, 0
    for t, track in enumerate(TRACKS):
        env = GateRaceEnv(track=track, env=WIND)
        obs, _ = env.reset(seed=t)
        target = STEPS_PER_API * (t + 1) // len(TRACKS)
        while steps < target:
            obs, reward, terminated, truncated, info = env.step(fuzz_actions(rng, (4,)))
            steps += 1
            assert np.isfinite(reward) and finite_tree(obs), (track, steps)
            if terminated or truncated:
                episodes += 1
                obs, _ = env.reset()
                assert finite_tree(obs)
        env.close()
    assert steps == STEPS_PER_API and episodes > 100


@pytest.mark.slow
def test_batched_torchrl_env_survives_fuzzed_actions():
    rng = np.random.default_rng(1)
    n, frames, episodes = 16, 0, 0
    for t, track in enumerate(TRACKS):
        env = make_torchrl_env({"env": WIND, "track": track}, num_envs=n)
        env.set_seed(100 * t)
        td = env.reset()
        target = STEPS_PER_API * (t + 1) // len(TRACKS)
        while frames < target:
            td["action"] = torch.as_tensor(fuzz_actions(rng, (n, 4)))
            stepped, td = env.step_and_maybe_reset(td)
            nxt = stepped["next"]
            frames += n
            for key in ("reward", "state", ("lidar", "points")):
                assert torch.isfinite(nxt[key]).all(), (track, frames, key)
            for key in ("state", ("lidar", "points")):  # the reset observations of the envs that ended
                assert torch.isfinite(td[key]).all(), (track, frames, key)
            episodes += int(nxt["done"].sum())
        env.close()
    assert frames >= STEPS_PER_API and episodes > 100
