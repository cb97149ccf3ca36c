"""The rival: its planned path respects its limits, it flies a lap, and replay equals live simulation."""

import math

import numpy as np
import pytest

from uav_torchrl.envs.config import TrackSource
from uav_torchrl.sim.rival import RivalParams, baseline_path, rival_start

from .conftest import fly, make_env


def test_planned_path_respects_speed_and_acceleration_limits():
    track = TrackSource("soccer_medium").fixed
    params = RivalParams()
    start, yaw = rival_start(track, params.start_offset)
    path = baseline_path(track, start, yaw, laps=1, params=params)
    assert path.speeds.max() <= params.max_speed + 1e-9
    dt = 0.2  # finite differences of positions (the dense samples' tangents are piecewise constant)
    pos = np.array([path.sample(t)[0] for t in np.arange(0, path.duration, dt)])
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / dt
    acc = np.linalg.norm(pos[2:] - 2 * pos[1:-1] + pos[:-2], axis=1) / dt**2
    assert speed.max() <= params.max_speed * 1.01
    assert np.percentile(acc, 99) <= params.max_accel * 1.1


def test_rival_flies_a_lap_without_collision():
    env = make_env(rival=True)
    env.reset(seed=0)
    infos, term, _ = fly(env, [0, 0, 0, 0], steps=500)  # the agent waits on the ground at the start
    assert not term
    laps = [i["rival_lap_time_s"] for i in infos if "rival_lap_time_s" in i]
    assert laps and 12 < laps[0] < 25
    assert infos[-1]["rival_gates_passed"] >= 12
    assert env.rival.flight is not None and not env.rival.flight.crashed


def test_replay_matches_live_simulation():
    live, replay = make_env(rival={"mode": "live"}), make_env(rival=True)
    assert replay.rival.replays and not live.rival.replays
    live.reset(seed=0)
    replay.reset(seed=0)
    for _ in range(200):
        a = live.step(np.zeros(4, np.float32))[4]
        b = replay.step(np.zeros(4, np.float32))[4]
        np.testing.assert_allclose(a["rival_position"], b["rival_position"], atol=1e-6)
        assert a["rival_gates_passed"] == b["rival_gates_passed"]  # replayed counters match the live ones
    assert b["rival_gates_passed"] >= 3


def test_agent_hovering_on_the_rival_line_is_hit_by_the_rival():
    env = make_env(rival=True)
    env.reset(seed=0)
    target = env.rival.flight.positions[240 * 3]  # where the rival will be 3 s after the start
    env.world.reset_drone(0, target, 0.0, spinning=True)
    infos, term, _ = fly(env, [0, 0, 0, 0], steps=100)
    assert term and infos[-1]["crash_cause"] == "drone"


def test_jitter_switches_the_rival_to_live_and_replay_mode_refuses_it():
    env = make_env(rival=True, gate_jitter={"position_m": 0.3, "yaw_deg": 0.0})
    assert not env.rival.replays
    with pytest.raises(ValueError, match="replay needs a fixed track"):
        from uav_torchrl.envs.gate_race import GateRaceEnv

        GateRaceEnv(env={"gate_jitter": {"position_m": 0.3}}, rival={"mode": "replay"})


def test_rival_reference_lap_on_the_episodes_jittered_track():
    """The rival's lap "in the same episode" when the agent's lap ends the episode first."""
    from uav_torchrl.envs.gate_race import GateRaceEnv

    env = GateRaceEnv(track="soccer_easy", rival={"enabled": True}, env={"gate_jitter": {"position_m": 0.3}})
    env.reset(seed=3)
    lap = env.rival_reference_lap()
    assert 14.0 < lap < 18.5, lap  # the planner at 10 m/s on the ~128 m lap (README: 15.96 s for the agent's start)
    assert env.rival_reference_lap() == lap  # cached per track
    off = GateRaceEnv(track="soccer_easy", rival={"enabled": False})
    off.reset(seed=0)
    assert math.isnan(off.rival_reference_lap())


@pytest.mark.parametrize("fraction", [0.2, 0.5])
def test_the_path_climbs_to_the_first_gate_height_where_climb_fraction_says(fraction):
    track = TrackSource("soccer_easy").fixed
    x, y, z, yaw_deg = track.start
    start, yaw = np.array([x, y, z]), math.radians(yaw_deg)
    path = baseline_path(track, start, yaw, laps=1, params=RivalParams(max_speed=15.0, max_accel=14.0,
                                                                         climb_fraction=fraction))
    first = track.gates[0].centre
    climb = start + fraction * np.array([math.cos(yaw), math.sin(yaw), 0.0]) * np.linalg.norm(first[:2] - start[:2])
    climb[2] = first[2]
    assert np.linalg.norm(path.positions - climb, axis=1).min() < 0.05  # the spline passes its waypoints
