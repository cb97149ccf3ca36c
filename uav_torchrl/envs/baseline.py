"""The baseline planner flying the agent's own drone through the env's action interface."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..sim.avoid import MOVING, avoid_moving
from ..sim.rival import RivalParams, SplinePilot, baseline_path

if TYPE_CHECKING:  # the planner reads an env; importing the env's module here would import torch for config checks
    from .gate_race import GateRaceEnv


TRACKING = ("time", "path")
LAUNCHES = ("path", "direct")
LAUNCH_CLIMB_GAIN = 2.5  # 1/s: the direct launch's vertical speed per metre below the first gate's centre
LAUNCH_CLIMB_LIMIT = 3.0  # m/s
NO_TURN_NEAR_GATE_M = 10.0  # closer to the next gate's centre the reactive planner only slows (a turn there misses it: ~1 s at 12 m/s)
RIVAL_RADIUS_M = 0.3  # the rival as the reactive planner keeps clear of it (a drone's arms reach ~0.2 m)


class BaselinePolicy:
    """Spline planner as a policy for ``GateRaceEnv`` (privileged: it reads the simulator's state and the
    episode's obstacles, and flies around them).

    Call ``reset()`` after ``env.reset()``; ``__call__()`` returns the normalised action (4,) that makes
    the controller track the timed spline from the spawn point through the remaining gates. ``params``
    (``RivalParams``: speed and acceleration limits) default to the env's rival, i.e. the same planner.
    ``tracking="time"`` follows the path's schedule (the rival); ``"path"`` follows the path from the
    point nearest the drone, whenever it gets there: the label a teacher should give a student that is
    behind or ahead of the schedule (imitation, ``algo/imitation.py``). ``launch="direct"`` flies at the
    first gate at the speed cap (climbing to its centre's height), until it passes it, and the path after
    it: tracked from a standstill, the path's schedule starts at 0 m/s and the drone chases it (the first
    gate 0.5 s later on soccer_easy: docs/lap_time.md). ``moving="timed"`` crosses a moving obstacle's sweep
    where its schedule finds it away (the rival's planner, planned once at the reset); ``"reactive"`` plans
    around the static ones only and, at every step, slows or turns its command away from what moves within
    the next 2 s (the moving obstacles and the rival: ``sim/avoid.py``), only slowing near the next gate: a
    line that depends on what is near now, not on the lap's clock.
    """

    def __init__(self, env: GateRaceEnv, params: RivalParams | None = None, tracking: str = "time",
                 launch: str = "path", moving: str = "timed"):
        if tracking not in TRACKING:
            raise ValueError(f"tracking must be one of {TRACKING}, got {tracking!r}")
        if launch not in LAUNCHES:
            raise ValueError(f"launch must be one of {LAUNCHES}, got {launch!r}")
        if moving not in MOVING:
            raise ValueError(f"moving must be one of {MOVING}, got {moving!r}")
        self.moving = moving
        self.env = env.unwrapped if hasattr(env, "unwrapped") else env
        self.params = params
        self.tracking = tracking
        self.launch = launch
        self.pilot: SplinePilot | None = None
        self._index = 0
        self._launching = False
        self._movers: tuple = ()

    def reset(self) -> None:
        env = self.env
        s = env.agent_state()
        rp = self.params if self.params is not None else env.rival_params
        planned = env.obstacles
        if self.moving == "reactive":  # the path goes around the static obstacles; the moving ones are the filter's
            self._movers = tuple(ob for ob in planned if ob.moves)
            planned = tuple(ob for ob in planned if not ob.moves)
        path = baseline_path(env.track, np.asarray(s.pos), s.yaw, env.params.laps, rp, first_gate=env.progress.next_gate,
                             obstacles=planned)
        self.pilot = SplinePilot(path, rp)
        self._index = 0
        self._launching = self.launch == "direct" and env.progress.next_gate == 0

    def _path_time(self, pos: np.ndarray) -> float:
        """Schedule time of the path sample nearest ``pos``, searched a little ahead of the last one (the
        path may pass near itself: a lap later, or the same gate twice)."""
        path = self.pilot.path
        window = path.positions[self._index:self._index + 60]  # ~15 m of path
        self._index += int(np.argmin(np.sum((window - pos) ** 2, axis=1)))
        return float(path.times[self._index])

    def __call__(self, obs=None) -> np.ndarray:
        env = self.env
        s = env.agent_state()
        t = env.t if self.tracking == "time" else self._path_time(np.asarray(s.pos))
        (vx, vy, vz), yaw_rate = self.pilot.command(s, t)
        a = env.params.action
        self._launching = self._launching and env.progress.next_gate == 0
        if self._launching:
            gate = env.track.gates[0].centre
            ahead = gate[:2] - np.asarray(s.pos)[:2]
            vx, vy = a.max_speed * ahead / max(float(np.linalg.norm(ahead)), 1e-6)
            vz = float(np.clip(LAUNCH_CLIMB_GAIN * (gate[2] - s.pos[2]), -LAUNCH_CLIMB_LIMIT, LAUNCH_CLIMB_LIMIT))
        if self.moving == "reactive":
            rival = env.rival_state()
            others = () if rival is None else ((rival.pos, rival.vel, RIVAL_RADIUS_M),)
            gate = env.track.gates[env.progress.next_gate].centre
            turns = float(np.linalg.norm(np.asarray(s.pos) - gate)) > NO_TURN_NEAR_GATE_M
            vx, vy, vz = avoid_moving(np.asarray(s.pos), np.asarray(s.vel), np.array([vx, vy, vz]), env.t,
                                      self._movers, others, turns)
        c, si = math.cos(s.yaw), math.sin(s.yaw)
        body = np.array([c * vx + si * vy, -si * vx + c * vy, vz]) / a.max_speed
        return np.clip(np.append(body, yaw_rate / a.max_yaw_rate), -1, 1).astype(np.float32)
