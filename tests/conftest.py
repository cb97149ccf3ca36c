"""Shared helpers for the tests: small tracks and envs built without the Hydra layer."""

from __future__ import annotations

import os

# One math thread per process: pytest-xdist runs two workers, and most tests start CLI subprocesses (which
# inherit this) on a 2-core machine; more threads only oversubscribe it.
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from uav_torchrl.envs.gate_race import GateRaceEnv  # noqa: E402


def straight_track(start=(0.0, 0.0, 2.0, 0.0), gates=((10.0, 0.0, 2.0, 0.0), (30.0, 0.0, 2.0, 0.0))) -> dict:
    """A track dict: drone spawned at ``start`` (in the air when z > 0.3), gates along +x by default."""
    x, y, z, yaw = start
    return {
        "name": "straight",
        "start": {"x": x, "y": y, "z": z, "yaw_deg": yaw},
        "gates": [{"x": gx, "y": gy, "z": gz, "yaw_deg": gyaw, "size": 1.6} for gx, gy, gz, gyaw in gates],
    }


def make_env(track="soccer_easy", rival=False, noise=True, **env) -> GateRaceEnv:
    """``rival``: False, True, or a mapping of rival settings (the rival on)."""
    lidar = {} if noise else {"noise": {"enabled": False}}
    rival = {"enabled": True, **rival} if isinstance(rival, dict) else {"enabled": rival}
    return GateRaceEnv(env=env, track=track, lidar=lidar, rival=rival)


def fly(env: GateRaceEnv, action, steps: int):
    """Step a constant action; stop early at termination. Returns (infos, terminated, truncated)."""
    infos, term, trunc = [], False, False
    for _ in range(steps):
        _, _, term, trunc, info = env.step(np.asarray(action, dtype=np.float32))
        infos.append(info)
        if term or trunc:
            break
    return infos, term, trunc


@pytest.fixture
def straight_env():
    env = make_env(straight_track(), noise=False)
    yield env
    env.close()
