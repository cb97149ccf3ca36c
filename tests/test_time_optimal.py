"""The time-optimal lap estimate: exact on a straight line, monotonic in the limits, and the shipped figure."""

import pytest

from uav_torchrl.bench.time_optimal import lap_time_estimate
from uav_torchrl.envs.config import TrackSource

from .conftest import straight_track


def test_on_a_straight_line_the_estimate_is_the_accelerate_then_cruise_time():
    # 30 m from a standstill: 3 s to reach 15 m/s at 5 m/s^2 (22.5 m), then 7.5 m at 15 m/s (0.5 s)
    track = TrackSource(straight_track()).track(None)
    assert lap_time_estimate(track, max_speed=15.0, max_accel=5.0) == pytest.approx(3.5, rel=0.01)
    # never reaching the cap: 30 m at 1 m/s^2 from rest takes sqrt(2 * 30 / 1) s
    assert lap_time_estimate(track, max_speed=15.0, max_accel=1.0) == pytest.approx(60 ** 0.5, rel=0.01)


def test_the_soccer_easy_estimate_and_its_limits():
    track = TrackSource("soccer_easy").track(None)
    tilt = lap_time_estimate(track)  # 15 m/s, g tan(60 deg)
    assert 8.5 < tilt < 10.0
    assert lap_time_estimate(track, 15.0, 10.0) > tilt and lap_time_estimate(track, 10.0) > tilt
    with pytest.raises(ValueError, match="max_speed and max_accel must be > 0, got 0"):
        lap_time_estimate(track, 0.0)


def test_the_estimate_places_the_climb_waypoint_where_the_lap_is_fastest():
    track = TrackSource("soccer_easy").track(None)
    best = lap_time_estimate(track, 15.0, 15.0)
    at_rivals = lap_time_estimate(track, 15.0, 15.0, climb_fraction=0.2)  # the rival's: a kink before gate 0
    assert best < at_rivals - 0.05
    assert best <= min(lap_time_estimate(track, 15.0, 15.0, climb_fraction=f) for f in (0.3, 0.5, 0.7))
    with pytest.raises(ValueError, match=r"rival.climb_fraction must lie in \(0, 1\).*got 1.5"):
        lap_time_estimate(track, 15.0, 15.0, climb_fraction=1.5)
