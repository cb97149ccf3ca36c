"""The reactive planner's filter (sim/avoid.py): what it predicts, what it picks, and a real flight with it."""

import numpy as np
import pytest

from uav_torchrl.envs.baseline import BaselinePolicy
from uav_torchrl.envs.gate_race import GateRaceEnv
from uav_torchrl.sim.avoid import AvoidParams, avoid_moving, candidates, flown
from uav_torchrl.sim.obstacles import Obstacle
from uav_torchrl.sim.rival import RivalParams


def crossing_sphere(centre_x: float, phase: float = 0.0) -> Obstacle:
    """A 0.5 m sphere sweeping +-3 m across the x axis at x=centre_x, 3 m/s at its fastest (straight motion)."""
    return Obstacle("sphere", np.array([centre_x, 0.0, 2.0]), np.full(3, 0.5), 0.0, np.array([0.0, 1.0, 0.0]),
                    amplitude=3.0, period=4.0, phase=phase, motion="straight")


def test_braking_takes_the_distance_the_acceleration_allows():
    at = flown(np.zeros(3), np.array([10.0, 0.0, 0.0]), np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]]),
               np.array([0.5, 1.0, 2.0, 3.0]), accel=5.0)
    np.testing.assert_allclose(at[0, :, 0], [4.375, 7.5, 10.0, 10.0])  # stops after 2 s and 10 m
    np.testing.assert_allclose(at[1, :, 0], [5.0, 10.0, 20.0, 30.0])


def test_a_clear_command_is_kept_and_a_sphere_about_to_cross_the_line_makes_it_wait():
    command = np.array([10.0, 0.0, 0.0])
    far = crossing_sphere(60.0)
    assert np.array_equal(avoid_moving(np.array([0.0, 0.0, 2.0]), command, command, 0.0, (far,)), command)
    # the sphere reaches the line 10 m ahead (y=0) at t=1 s, just when the drone would: it slows along the line
    near = crossing_sphere(10.0, phase=0.0)
    assert abs(near.position(1.0)[1]) < 1e-9
    out = avoid_moving(np.array([0.0, 0.0, 2.0]), command, command, 0.0, (near,))
    assert out[1] == 0.0 and 0.0 <= out[0] < 10.0
    # it keeps the margin over the horizon: flying what it picked never comes closer than the sphere's reach
    params = AvoidParams()
    taus = np.linspace(0.1, params.horizon_s, 20)
    path = flown(np.array([0.0, 0.0, 2.0]), command, out[None], taus, params.accel)[0]
    assert np.min(np.linalg.norm(path - near.positions(taus), axis=1)) >= 0.5 + params.margin_m - 1e-6
    # near a gate it only slows, never turns; a rival ahead at its speed is a mover like the others
    rows = {tuple(r) for r in candidates(command)[::9]}
    assert tuple(avoid_moving(np.array([0.0, 0.0, 2.0]), command, command, 0.0, (near,), turns=False)) in rows
    rival = ((np.array([3.0, 0.0, 2.0]), np.array([2.0, 0.0, 0.0]), 0.3),)
    assert avoid_moving(np.array([0.0, 0.0, 2.0]), command, command, 0.0, (), rival)[0] < 10.0


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="predict must be one of"):
        AvoidParams(predict="oracle")
    with pytest.raises(ValueError, match="horizon_s > 0"):
        AvoidParams(horizon_s=0.0)


def test_the_reactive_planner_flies_dynamic_layouts_without_touching_a_moving_obstacle():
    """Real flights (rival off): the reactive teacher at the imitation limits laps 3 dynamic layouts and
    never comes within a sphere's radius plus 0.2 m of one."""
    env = GateRaceEnv(env={"start_jitter": {"position_m": 0.5, "yaw_deg": 10.0}, "gate_jitter": {"position_m": 0.3}},
                      obstacles={"kind": "dynamic"}, rival={"enabled": False})
    policy = BaselinePolicy(env, RivalParams(max_speed=12.0, max_accel=7.0), tracking="path", moving="reactive")
    for seed in range(3):
        env.reset(seed=seed)
        policy.reset()
        closest, done = np.inf, False
        while not done:
            _, _, terminated, truncated, info = env.step(policy())
            done = terminated or truncated
            pos = np.asarray(env.agent_state().pos)
            closest = min(closest, min(np.linalg.norm(pos - env.obstacle_positions()[i]) - ob.radius
                                       for i, ob in enumerate(env.obstacles) if ob.moves))
        assert info["completed"] and not info["crashed"], (seed, info["crash_cause"])
        assert closest > 0.2, (seed, closest)
