"""Gate passage and crashes: one pass for a straight flight, none backwards or around, bars crash."""

import numpy as np

from uav_torchrl.sim.track import Gate, gate_crossing

from .conftest import fly, make_env, straight_track

GATE = Gate(x=10.0, y=0.0, z=2.0, yaw_deg=0.0, size=1.6)


def segments(points):
    p = np.asarray(points, dtype=float)
    return p[:-1], p[1:]


def test_gate_crossing_geometry():
    assert gate_crossing(*segments([[9.5, 0.2, 2.1], [10.5, 0.2, 2.1]]), GATE) == 0
    assert gate_crossing(*segments([[10.5, 0.0, 2.0], [9.5, 0.0, 2.0]]), GATE) == -1  # backwards
    assert gate_crossing(*segments([[9.5, 1.2, 2.0], [10.5, 1.2, 2.0]]), GATE) == -1  # beside the opening
    assert gate_crossing(*segments([[9.5, 0.0, 3.0], [10.5, 0.0, 3.0]]), GATE) == -1  # above it
    assert gate_crossing(*segments([[8, 0, 2], [9, 0, 2], [10.2, 0, 2]]), GATE) == 1  # index of the crossing segment


def test_straight_flight_through_a_gate_counts_exactly_one_pass(straight_env):
    env = straight_env
    env.reset(seed=0)
    infos, term, _ = fly(env, [5 / 15, 0, 0, 0], steps=60)  # 5 m/s for 3 s: x from 0 to ~14 m
    assert not term
    assert infos[-1]["gates_passed"] == 1 and infos[-1]["next_gate"] == 1
    assert sum(i["reward_terms"]["gate_pass"] > 0 for i in infos) == 1
    assert infos[-1]["position"][0] > 11


def test_backwards_flight_counts_no_pass():
    env = make_env(straight_track(start=(14.0, 0.0, 2.0, 180.0)), noise=False)
    env.reset(seed=0)
    infos, term, _ = fly(env, [5 / 15, 0, 0, 0], steps=40)  # heading -x: through gate 0 the wrong way
    assert not term
    assert infos[-1]["position"][0] < 8
    assert infos[-1]["gates_passed"] == 0


def test_flying_around_a_gate_counts_no_pass():
    env = make_env(straight_track(start=(0.0, 2.5, 2.0, 0.0)), noise=False)
    env.reset(seed=0)
    infos, term, _ = fly(env, [5 / 15, 0, 0, 0], steps=60)  # 2.5 m to the left of the gate centre
    assert not term
    assert infos[-1]["position"][0] > 11
    assert infos[-1]["gates_passed"] == 0


def test_hitting_a_bar_terminates_as_a_crash():
    top_bar_z = 2.0 + 0.8 + 0.075  # centre height of the upper bar
    env = make_env(straight_track(start=(0.0, 0.0, top_bar_z, 0.0)), noise=False)
    env.reset(seed=0)
    infos, term, trunc = fly(env, [5 / 15, 0, 0, 0], steps=60)
    assert term and not trunc
    assert infos[-1]["crashed"] and infos[-1]["crash_cause"] == "gate"
    assert infos[-1]["gates_passed"] == 0
    assert infos[-1]["reward_terms"]["crash"] < 0


def test_flying_into_the_ground_is_a_crash_but_resting_at_the_start_is_not():
    env = make_env("soccer_easy", noise=False)
    env.reset(seed=0)
    infos, term, _ = fly(env, [0, 0, 0, 0], steps=20)  # on the ground at the start: not airborne yet
    assert not term
    fly(env, [0, 0, 0.2, 0], steps=20)  # climb ~3 m
    infos, term, _ = fly(env, [0, 0, -0.3, 0], steps=60)
    assert term and infos[-1]["crash_cause"] == "ground"
