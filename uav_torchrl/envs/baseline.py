"""The baseline planner flying the agent's own drone through the env's action interface."""

from __future__ import annotations

import math

import numpy as np

from ..sim.rival import SplinePilot, baseline_path
from .gate_race import GateRaceEnv


class BaselinePolicy:
    """Spline planner as a policy for ``GateRaceEnv`` (privileged: it reads the simulator's state).

    Call ``reset()`` after ``env.reset()``; ``__call__()`` returns the normalised action (4,) that makes
    the controller track the timed spline from the spawn point through the remaining gates.
    """

    def __init__(self, env: GateRaceEnv):
        self.env = env.unwrapped if hasattr(env, "unwrapped") else env
        self.pilot: SplinePilot | None = None

    def reset(self) -> None:
        env = self.env
        s = env.world.states[0]
        rp = env.rival_params
        path = baseline_path(env.track, np.asarray(s.pos), s.yaw, env.params.laps, rp, first_gate=env.progress.next_gate)
        self.pilot = SplinePilot(path, rp)

    def __call__(self, obs=None) -> np.ndarray:
        env = self.env
        s = env.world.states[0]
        (vx, vy, vz), yaw_rate = self.pilot.command(s, env.t)
        c, si = math.cos(s.yaw), math.sin(s.yaw)
        a = env.params.action
        body = np.array([c * vx + si * vy, -si * vx + c * vy, vz]) / a.max_speed
        return np.clip(np.append(body, yaw_rate / a.max_yaw_rate), -1, 1).astype(np.float32)
