"""The rival's flight, simulated live or recorded once per track and replayed.

The rival's flight does not depend on the agent until they touch, and touching ends the agent's episode,
so on a fixed track (no gate jitter, no per-episode tracks, no wind) it is the same in every episode.
``record_rival_flight`` flies it once in a private PyBullet world with the same drone, controller and
pilot, and the race world then replays its pose and velocity at every physics step (1.4 us instead of
~30 us for controller + motors). PyBullet still sees the rival body, so contacts and LiDAR returns are
unchanged. ``rival.mode`` chooses: ``live``, ``replay``, or ``auto`` (replay where the flight is fixed).
``Rival`` is the one object an env holds for its rival, live or replayed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .controller import ControllerGains
from .lidar import LidarParams
from .obstacles import Obstacle
from .quadrotor import QuadrotorParams
from .race import RaceProgress, ReplayedProgress
from .rival import RivalParams, SplinePilot, baseline_path, rival_start
from .track import Track
from .world import RaceWorld
from .world_params import WorldParams

RIVAL_MODES = ("auto", "live", "replay")


@dataclass(frozen=True)
class RivalFlight:
    """Rival state at every physics step from t = 0: positions, quaternions, linear and angular velocity."""

    positions: np.ndarray  # (N, 3)
    quats: np.ndarray  # (N, 4) x, y, z, w
    velocities: np.ndarray  # (N, 3)
    omegas: np.ndarray  # (N, 3)
    lap_times: tuple[float, ...]
    pass_times: tuple[float, ...]  # sim time of each gate passage
    crashed: bool

    @property
    def steps(self) -> int:
        return len(self.positions)

    def pose(self, index: int) -> tuple:
        """(pos, quat, vel, omega) as tuples of floats at physics step ``index`` (clamped to the end).

        PyBullet converts tuples ~10x faster than numpy rows, and this runs at every physics step.
        """
        rows = self.__dict__.get("_rows")
        if rows is None:
            rows = list(zip(*(map(tuple, a.tolist()) for a in (self.positions, self.quats, self.velocities, self.omegas))))
            object.__setattr__(self, "_rows", rows)
        return rows[min(index, len(rows) - 1)]


_CACHE: dict[tuple, RivalFlight] = {}


def record_rival_flight(
    world: WorldParams, drone: QuadrotorParams, gains: ControllerGains, track: Track, rival: RivalParams,
    obstacles: tuple[Obstacle, ...] = (),
) -> RivalFlight:
    """Fly the baseline pilot alone on ``track`` (among ``obstacles``, which it flies around) in a private
    world until its path ends or it hits something."""
    key = (track, repr(world), repr(drone), repr(gains), repr(rival), repr(obstacles))
    if key in _CACHE:
        return _CACHE[key]
    world_of_one = RaceWorld(world, drone, gains, LidarParams(channels=1, rays_per_channel=1), track, with_rival=False)
    private = world_of_one.slot(0)
    try:
        private.set_obstacles(obstacles)
        start, yaw = rival_start(track, rival.start_offset)
        pilot = SplinePilot(baseline_path(track, start, yaw, rival.laps, rival, obstacles=obstacles), rival)
        private.reset_drone(0, start, yaw, spinning=start[2] > 0.3)
        progress = RaceProgress(track, rival.laps, private.physics_dt)
        states = [private.state(0)]
        t = 0.0
        crashed = False
        while t < pilot.done_time and not progress.finished:
            velocity, yaw_rate = pilot.command(private.state(0), t)
            result = private.step([(*velocity, yaw_rate)], record=states)
            progress.update(result.agent_positions, t)
            t += result.substeps_run * private.physics_dt
            if result.contact is not None:
                crashed = True
                break
        flight = RivalFlight(
            positions=np.array([s.pos for s in states]),
            quats=np.array([s.quat for s in states]),
            velocities=np.array([s.vel for s in states]),
            omegas=np.array([s.omega for s in states]),
            lap_times=tuple(progress.lap_times),
            pass_times=tuple(progress.pass_times),
            crashed=crashed,
        )
    finally:
        world_of_one.close()
    if len(_CACHE) >= 8:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = flight
    return flight


class Rival:
    """The baseline racer of one race, behind one interface whether it is flown live or replayed.

    In: ``RivalParams`` (``params.mode`` picks live or replay, see ``replays``), the world, drone and
    controller parameters (to record a flight), and whether its flight is the same in every episode
    (``fixed``). Per episode ``reset(track, obstacles)`` gives its start ``(position, yaw)``; it flies around
    the episode's obstacles (``sim/detour.py``). Per control step:
    ``command(state, t)`` -> ``(command (4,), replay)``: the velocity setpoint and yaw rate for a live
    rival, or ``(zeros, (flight, first physics step))`` for a replayed one (``RaceWorld.step`` moves it
    along the flight); then ``advance(result, t0, t, hit_gate)`` counts its gates and laps and says
    whether its flight is over (the env then parks it). ``progress``: ``gates_passed``, ``lap_times``.
    """

    def __init__(self, params: RivalParams, world: WorldParams, drone: QuadrotorParams, gains: ControllerGains,
                 fixed: bool):
        if params.mode == "replay" and not fixed:
            raise ValueError("rival.mode=replay needs a fixed track: no gate jitter, no per-episode tracks, no wind")
        self.params, self._world, self._drone, self._gains = params, world, drone, gains
        self.replays = params.mode == "replay" or (params.mode == "auto" and fixed)
        self.flight: RivalFlight | None = None
        self.pilot: SplinePilot | None = None
        self.progress: RaceProgress | ReplayedProgress | None = None
        self._paths: dict[tuple, object] = {}
        self._step = 0
        self._obstacles: tuple[Obstacle, ...] = ()

    def reset(self, track: Track, obstacles: tuple[Obstacle, ...] = ()) -> tuple[np.ndarray, float]:
        p = self.params
        start, yaw = rival_start(track, p.start_offset)
        self._step = 0
        self._obstacles = obstacles
        if self.replays:
            self.flight = record_rival_flight(self._world, self._drone, self._gains, track, p)
            self.progress = ReplayedProgress(self.flight.pass_times, self.flight.lap_times, len(track.gates))
            return start, yaw
        self.progress = RaceProgress(track, p.laps, 1.0 / self._world.physics_hz)
        key = (track, tuple(start), p.laps)
        if obstacles:  # a new layout every episode: nothing to keep
            self.pilot = SplinePilot(baseline_path(track, start, yaw, p.laps, p, obstacles=obstacles), p)
            return start, yaw
        if key not in self._paths:
            self._paths = {key: baseline_path(track, start, yaw, p.laps, p)}  # keep the latest only
        self.pilot = SplinePilot(self._paths[key], p)
        return start, yaw

    def command(self, state, t: float) -> tuple[np.ndarray, tuple | None]:
        if self.replays:
            return np.zeros(4), (self.flight, self._step)
        velocity, yaw_rate = self.pilot.command(state, t)
        return np.array([*velocity, yaw_rate]), None

    def advance(self, result, t0: float, t: float, hit_gate) -> bool:
        """After a control period (``result``: the world's ``StepResult``, from sim time ``t0`` to ``t``);
        ``hit_gate()`` asks the world whether a live rival touches a gate. True: its flight is over."""
        self._step += result.substeps_run
        if self.replays:
            self.progress.advance(t)
            return self._step >= self.flight.steps - 1
        self.progress.update(result.rival_positions, t0)
        return hit_gate() or t >= self.pilot.done_time

    def reference_lap(self, track: Track) -> float:
        """Its first lap on ``track`` flown alone from its start (NaN if it hits a gate first)."""
        if self.progress is not None and self.progress.lap_times:
            return float(self.progress.lap_times[0])
        flight = record_rival_flight(self._world, self._drone, self._gains, track, self.params, self._obstacles)
        return float(flight.lap_times[0]) if flight.lap_times else math.nan
