"""A time-optimal lap estimate under the env's limits, to judge a lap time against.

In: a track, the action's speed cap (``env.action.max_speed``), the controller's tilt limit and the
drone's drag. Out: the lap time of a point mass flying the planner's spline (start, climb, the gate
centres in order, then straight on) from a standstill, with the speed capped and the acceleration within
a budget shared by the tangential and centripetal parts (the friction circle), timed like the race: from
t = 0 to the last gate. The climb waypoint is placed where it gives the fastest lap (the rival's 20% of
the way to the first gate makes a kink that costs ~0.13 s on soccer_easy).

The acceleration budget is the horizontal acceleration the tilt limit allows at constant height,
``g * tan(max_tilt)`` (17.0 m/s^2 at 60 deg: the thrust, 4.2x the weight, is not the limit), less the drag
at the speed cap for the "with drag" figure. What the estimate leaves out makes it neither bound exactly:
the path is the centreline spline (a racer cuts the turns inside the 1.6 m openings: faster), the attitude
and motor lags are ignored (slower), and the climbs are taken at the same budget.

``python -m uav_torchrl.bench.time_optimal [track name or YAML path]`` prints both figures (soccer_easy).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from ..envs.config import TrackSource
from ..sim.controller import ControllerGains
from ..sim.quadrotor import GRAVITY, QuadrotorParams
from ..sim.rival import RivalParams, TimedPath, baseline_path
from ..sim.track import Track

__all__ = ["estimate_path", "fastest_climb_fraction", "lap_time_estimate"]


def tilt_limited_accel() -> float:
    """The horizontal acceleration (m/s^2) the controller's tilt limit allows at constant height."""
    return GRAVITY * math.tan(math.radians(ControllerGains().max_tilt_deg))


CLIMB_FRACTIONS = np.round(np.arange(0.1, 0.91, 0.05), 2)  # where the climb waypoint is tried


def estimate_path(track: Track, max_speed: float, max_accel: float, climb_fraction: float) -> tuple[TimedPath, int]:
    """The timed spline the estimate flies, and its sample nearest the last gate centre (where the lap ends)."""
    if not (max_speed > 0 and max_accel > 0):
        raise ValueError(f"max_speed and max_accel must be > 0, got {max_speed}, {max_accel}")
    x, y, z, yaw_deg = track.start
    limits = RivalParams(max_speed=max_speed, max_accel=max_accel, climb_fraction=climb_fraction)
    # run out far past the last gate: the race's timer stops there, so the estimate does not brake for it
    path = baseline_path(track, np.array([x, y, z]), math.radians(yaw_deg), 1, limits,
                         exit_m=4 * max_speed ** 2 / max_accel)
    return path, int(np.argmin(np.linalg.norm(path.positions - track.gates[-1].centre, axis=1)))


def _lap(track: Track, max_speed: float, max_accel: float, climb_fraction: float) -> float:
    path, last = estimate_path(track, max_speed, max_accel, climb_fraction)
    return float(path.times[last])


def fastest_climb_fraction(track: Track, max_speed: float, max_accel: float) -> float:
    """The one of ``CLIMB_FRACTIONS`` that gives the fastest estimated lap."""
    return min((float(f) for f in CLIMB_FRACTIONS), key=lambda f: _lap(track, max_speed, max_accel, f))


def lap_time_estimate(track: Track, max_speed: float = 15.0, max_accel: float | None = None,
                      climb_fraction: float | None = None) -> float:
    """Seconds from a standstill at the track's start to the last gate centre, on the planner's spline.

    ``max_accel`` (m/s^2) defaults to the tilt limit's ``g * tan(max_tilt)``; ``climb_fraction`` (the climb
    waypoint's place, ``RivalParams.climb_fraction``) to the fastest of ``CLIMB_FRACTIONS``."""
    if max_accel is None:
        max_accel = tilt_limited_accel()
    if climb_fraction is None:  # the fastest lap over the climb waypoints tried
        return min(_lap(track, max_speed, max_accel, float(f)) for f in CLIMB_FRACTIONS)
    return _lap(track, max_speed, max_accel, climb_fraction)


def drag_at(speed: float, params: QuadrotorParams | None = None) -> float:
    """Deceleration (m/s^2) of the horizontal body drag at ``speed``."""
    params = params or QuadrotorParams()
    return params.drag_xy * speed / params.mass


def main(argv: list[str]) -> None:
    name = argv[0] if argv else "soccer_easy"
    track = TrackSource(name).track(np.random.default_rng(0))
    tilt = tilt_limited_accel()
    no_drag = lap_time_estimate(track, 15.0, tilt)
    with_drag = lap_time_estimate(track, 15.0, tilt - drag_at(15.0))
    print(f"{track.name}: time-optimal lap estimate {no_drag:.2f} s at 15 m/s and {tilt:.1f} m/s^2 "
          f"(the tilt limit), {with_drag:.2f} s with the drag at 15 m/s taken off ({tilt - drag_at(15.0):.1f} m/s^2)")


if __name__ == "__main__":
    main(sys.argv[1:])
