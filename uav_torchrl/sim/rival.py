"""The baseline racer: a time-parameterised spline through the gate centres, tracked by the controller.

As in the AirSim Drone Racing Lab's baseline, the path is a smooth spline (centripetal Catmull-Rom)
from the start through every gate centre, lap after lap, timed so that speed stays within ``max_speed``
and acceleration (tangential and centripetal together) within ``max_accel``. ``SplinePilot`` turns the
timed path into the velocity + yaw-rate commands that the cascaded controller takes: the path velocity as
feed-forward (taken ``lookahead_s`` ahead to make up for the velocity loop's lag) plus a proportional
pull back onto the path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .detour import clearance, detour, time_crossings
from .native import speed_profile as native_speed_profile
from .obstacles import Obstacle
from .quadrotor import DroneState
from .track import Track


@dataclass
class RivalParams:
    """Baseline planner limits and the rival's start."""

    enabled: bool = True
    mode: str = "auto"  # live | replay | auto (replay when the rival's flight is the same every episode)
    max_speed: float = 10.0  # m/s
    max_accel: float = 5.0  # m/s^2
    laps: int = 2  # laps the rival flies, then it leaves the field
    start_offset: tuple[float, float, float] = (0.0, -2.0, 0.0)  # m from the agent's start, start-yaw frame
    position_gain: float = 3.0  # 1/s, pull towards the path
    lookahead_s: float = 0.25  # s: velocity feed-forward taken this far ahead (~ the velocity loop's lag)
    yaw_gain: float = 3.0  # 1/s
    obstacle_margin_m: float = 1.2  # the path's clearance from an obstacle's footprint (sim/detour.py)
    climb_fraction: float = 0.2  # the path's climb waypoint, at the first gate's height, this far along the way to it

    def __post_init__(self) -> None:
        if self.max_speed <= 0 or self.max_accel <= 0:
            raise ValueError(f"rival.max_speed and rival.max_accel must be > 0, got {self.max_speed}, {self.max_accel}")
        if self.mode not in ("auto", "live", "replay"):
            raise ValueError(f"rival.mode must be one of auto, live, replay; got {self.mode!r}")
        if self.laps < 1:
            raise ValueError(f"rival.laps must be >= 1, got {self.laps}")
        if not (math.isfinite(self.obstacle_margin_m) and self.obstacle_margin_m > 0):
            raise ValueError(f"rival.obstacle_margin_m must be > 0 (m), got {self.obstacle_margin_m}")
        if not 0.0 < self.climb_fraction < 1.0:
            raise ValueError(f"rival.climb_fraction must lie in (0, 1) (of the way to the first gate), got {self.climb_fraction}")


def catmull_rom(points: np.ndarray, samples_per_segment: int = 40, alpha: float = 0.5) -> np.ndarray:
    """Centripetal Catmull-Rom spline through ``points`` (N, 3), ends padded by reflection. (M, 3): every
    segment at once (segment ``i`` on axis 0, its samples on axis 1)."""
    p = np.concatenate([2 * points[:1] - points[1:2], points, 2 * points[-1:] - points[-2:-1]])
    p0, p1, p2, p3 = (p[k:len(p) - 3 + k, None] for k in range(4))  # (S, 1, 3) each
    step = np.sqrt(np.sum(np.diff(p, axis=0) ** 2, axis=1)) ** alpha + 1e-9
    t1 = step[:-2, None, None]
    t2 = t1 + step[1:-1, None, None]
    t3 = t2 + step[2:, None, None]
    u = np.linspace(0.0, 1.0, samples_per_segment, endpoint=False)[None, :, None]
    t = t1 + u * (t2 - t1)
    a1 = (t1 - t) / t1 * p0 + t / t1 * p1
    a2 = (t2 - t) / (t2 - t1) * p1 + (t - t1) / (t2 - t1) * p2
    a3 = (t3 - t) / (t3 - t2) * p2 + (t - t2) / (t3 - t2) * p3
    b1 = (t2 - t) / t2 * a1 + t / t2 * a2
    b2 = (t3 - t) / (t3 - t1) * a2 + (t - t1) / (t3 - t1) * a3
    curve = (t2 - t) / (t2 - t1) * b1 + (t - t1) / (t2 - t1) * b2
    return np.concatenate([curve.reshape(-1, 3), points[-1:]])


def speed_profile(v: np.ndarray, ds: np.ndarray, curvature: np.ndarray, max_accel: float) -> None:
    """Limit the speeds ``v`` (in place) by acceleration forwards and braking backwards, each within the
    tangential budget left beside the lateral acceleration (``_flight.c``'s ``speed_profile`` is the same in C)."""

    def tangential_budget(i: int, speed: float) -> float:
        lateral = speed * speed * curvature[i]
        return max_accel * math.sqrt(max(0.0, 1.0 - min(1.0, lateral / max_accel) ** 2)) + 1e-3

    for i in range(len(v) - 1):  # accelerate forwards
        v[i + 1] = min(v[i + 1], math.sqrt(v[i] ** 2 + 2 * tangential_budget(i, v[i]) * ds[i]))
    for i in range(len(v) - 2, -1, -1):  # brake backwards
        v[i] = min(v[i], math.sqrt(v[i + 1] ** 2 + 2 * tangential_budget(i + 1, v[i + 1]) * ds[i]))


class TimedPath:
    """A path sampled densely with a speed profile: ``sample(t)`` gives position and velocity at time t.

    In: ``positions`` (M, 3), the speed and acceleration limits, and optionally a speed cap per sample."""

    def __init__(self, positions: np.ndarray, max_speed: float, max_accel: float, speed_cap: np.ndarray | None = None):
        seg = np.diff(positions, axis=0)
        ds = np.linalg.norm(seg, axis=1)
        keep = np.concatenate([[True], ds > 1e-6])
        positions = positions[keep]
        if speed_cap is not None:  # per sample of ``positions``, or of the path kept (a slower stretch: sim/detour.py)
            speed_cap = np.asarray(speed_cap, float)
            speed_cap = speed_cap[keep] if len(speed_cap) == len(keep) else speed_cap
        ds = np.linalg.norm(np.diff(positions, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(ds)])
        tangent = np.gradient(positions, s, axis=0)
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
        curvature = np.linalg.norm(np.gradient(tangent, s, axis=0), axis=1)
        v_lat = np.sqrt(max_accel / np.maximum(curvature, 1e-9))
        v = np.minimum(v_lat, max_speed)
        if speed_cap is not None:
            v = np.minimum(v, speed_cap)
        v[0] = v[-1] = 0.0

        if not native_speed_profile(v, ds, curvature, max_accel):
            speed_profile(v, ds, curvature, max_accel)
        v_mid = np.maximum(0.5 * (v[1:] + v[:-1]), 1e-3)
        self.times = np.concatenate([[0.0], np.cumsum(ds / v_mid)])
        self.positions = positions
        self.speeds = v
        self.tangents = tangent
        self.arc_length = s

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def positions_at(self, times: np.ndarray) -> np.ndarray:
        """(T, 3) the scheduled positions at ``times`` (T,) (clamped to the path's ends)."""
        t = np.clip(np.asarray(times, float), 0.0, self.duration)
        return np.stack([np.interp(t, self.times, self.positions[:, k]) for k in range(3)], axis=1)

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        t = min(max(t, 0.0), self.duration)
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        i = min(max(i, 0), len(self.times) - 2)
        w = (t - self.times[i]) / max(self.times[i + 1] - self.times[i], 1e-9)
        pos = (1 - w) * self.positions[i] + w * self.positions[i + 1]
        speed = (1 - w) * self.speeds[i] + w * self.speeds[i + 1]
        return pos, speed * self.tangents[i]


def rival_start(track: Track, offset) -> tuple[np.ndarray, float]:
    """Start position of a drone offset from the track start in the start-yaw frame, and its yaw."""
    x, y, z, yaw_deg = track.start
    yaw = math.radians(yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy, dz = offset
    return np.array([x + c * dx - s * dy, y + s * dx + c * dy, z + dz]), yaw


def baseline_path(track: Track, start: np.ndarray, yaw: float, laps: int, params: RivalParams, first_gate: int = 0,
                  exit_m: float = 5.0, obstacles: tuple[Obstacle, ...] = ()) -> TimedPath:
    """Spline from ``start`` through ``laps`` laps of gate centres (from ``first_gate``) and ``exit_m`` past the
    last, where it stops; around ``obstacles`` (``sim/detour.py``): sideways around the static ones, and
    across a moving one's sweep where the schedule finds it away (its clock and the path's time both start
    at the reset), or around its whole sweep where no crossing can be timed."""
    centres = track.centres
    n = len(centres)
    order = [(first_gate + k) % n for k in range(laps * n)]
    first = centres[order[0]]
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    climb = start + params.climb_fraction * heading * np.linalg.norm(first[:2] - start[:2])
    climb[2] = max(start[2], first[2])
    last = track.gates[order[-1]]
    exit_point = last.centre + exit_m * last.normal
    waypoints = np.concatenate([start[None], climb[None], centres[order], exit_point[None]])
    def retime(w: np.ndarray, cap: np.ndarray | None = None) -> TimedPath:
        return TimedPath(catmull_rom(w), params.max_speed, params.max_accel, cap)

    around = tuple(ob for ob in obstacles if not ob.moves)  # flown around: the static ones, and below
    moving = tuple(ob for ob in obstacles if ob.moves)
    while True:
        path_waypoints = _around_footprints(waypoints, around, params)
        path = retime(path_waypoints)
        if not moving:
            return path
        path, missed = time_crossings(path_waypoints, path, moving, params.obstacle_margin_m, retime)
        if not missed:  # else a moving one no crossing could time is flown around, sweep and all
            return path
        around, moving = around + missed, tuple(ob for ob in moving if ob is not missed[0])


def _around_footprints(waypoints: np.ndarray, obstacles: tuple[Obstacle, ...], params: RivalParams) -> np.ndarray:
    """``waypoints`` with detours around ``obstacles``' footprints (the margin grows by half a metre, up to
    three times, until the spline clears every footprint by half the margin)."""
    margin, detoured = params.obstacle_margin_m, waypoints
    for _ in range(4):
        if clearance(catmull_rom(detoured), obstacles) >= 0.5 * params.obstacle_margin_m:
            break
        detoured = detour(waypoints, obstacles, margin)
        margin += 0.5
    return detoured


class SplinePilot:
    """Flies a ``TimedPath``: ``command(state, t)`` -> (world velocity setpoint (3,), yaw rate)."""

    def __init__(self, path: TimedPath, params: RivalParams):
        self.path = path
        self.params = params

    def command(self, state: DroneState, t: float) -> tuple[tuple[float, float, float], float]:
        pos_ref, _ = self.path.sample(t)
        _, vel_ref = self.path.sample(t + self.params.lookahead_s)
        v = vel_ref + self.params.position_gain * (pos_ref - np.asarray(state.pos))
        speed = float(np.linalg.norm(v))
        limit = self.params.max_speed * 1.2
        if speed > limit:
            v *= limit / speed
        yaw_rate = 0.0
        if np.linalg.norm(vel_ref[:2]) > 0.5:
            desired = math.atan2(vel_ref[1], vel_ref[0])
            err = (desired - state.yaw + math.pi) % (2 * math.pi) - math.pi
            yaw_rate = self.params.yaw_gain * err
        return (float(v[0]), float(v[1]), float(v[2])), yaw_rate

    @property
    def done_time(self) -> float:
        return self.path.duration
