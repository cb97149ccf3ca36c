"""The rival's flight, simulated live or recorded once per track and replayed.

The rival's flight does not depend on the agent until they touch, and touching ends the agent's episode,
so on a fixed track (no gate jitter, no per-episode tracks, no wind) it is the same in every episode.
``record_rival_flight`` flies it once in a private PyBullet world with the same drone, controller and
pilot, and the race world then replays its pose and velocity at every physics step (1.4 us instead of
~30 us for controller + motors). PyBullet still sees the rival body, so contacts and LiDAR returns are
unchanged. ``rival.mode`` chooses: ``live``, ``replay``, or ``auto`` (replay where the flight is fixed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .controller import ControllerGains
from .lidar import LidarParams
from .quadrotor import QuadrotorParams
from .race import RaceProgress
from .rival import RivalParams, SplinePilot, baseline_path, rival_start
from .track import Track
from .world import RaceWorld, WorldParams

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
    world: WorldParams, drone: QuadrotorParams, gains: ControllerGains, track: Track, rival: RivalParams
) -> RivalFlight:
    """Fly the baseline pilot alone on ``track`` in a private world until its path ends or it hits a gate."""
    key = (track, repr(world), repr(drone), repr(gains), repr(rival))
    if key in _CACHE:
        return _CACHE[key]
    world_of_one = RaceWorld(world, drone, gains, LidarParams(channels=1, rays_per_channel=1), track, with_rival=False)
    private = world_of_one.slot(0)
    try:
        start, yaw = rival_start(track, rival.start_offset)
        pilot = SplinePilot(baseline_path(track, start, yaw, rival.laps, rival), rival)
        private.reset_drone(0, start, yaw, spinning=start[2] > 0.3)
        progress = RaceProgress(track, rival.laps, private.physics_dt)
        states = [private.state(0)]
        t, dt = 0.0, 1.0 / world.control_hz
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
