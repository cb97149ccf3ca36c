"""Flight physics: hover, free fall, velocity tracking and limits of the quadrotor + controller."""

import math

import numpy as np
import pybullet as pb
import pytest

from uav_torchrl.sim.quadrotor import GRAVITY, QuadrotorParams

from .conftest import fly, make_env, straight_track


def test_hover_holds_altitude_and_thrust_equals_weight(straight_env):
    env = straight_env
    env.reset(seed=0)
    z0 = env.agent_state().pos[2]
    infos, term, trunc = fly(env, [0, 0, 0, 0], steps=5 * 20)  # 5 s at 20 Hz
    assert not term and not trunc
    heights = np.array([i["position"][2] for i in infos])
    assert np.max(np.abs(heights - z0)) < 0.05
    assert env.world.last_thrust == pytest.approx(env.params.drone.weight, rel=0.01)


def test_motors_off_free_fall_at_g():
    env = make_env(straight_track(start=(0.0, 0.0, 20.0, 0.0)), noise=False, drone={"drag_xy": 0.0, "drag_z": 0.0})
    env.reset(seed=0)
    world = env.world.world  # the RaceWorld; drone 0 is the agent
    world.rotors.rpm[0] = 0.0
    agent, body = np.array([0]), [world.body_ids[0]]
    z0 = world.pos[0, 2]
    steps = 120  # 0.5 s at 240 Hz
    for _ in range(steps):
        force, torque = world.rotors.wrench(agent, np.zeros((1, 4)), world.rot[agent], world.vel[agent])
        pb.applyExternalForce(body[0], -1, force[0].tolist(), world.pos[0].tolist(), pb.WORLD_FRAME,
                              physicsClientId=world.client)
        pb.stepSimulation(physicsClientId=world.client)
        world._read(agent, body)
    t = steps / 240.0
    assert z0 - world.pos[0, 2] == pytest.approx(0.5 * GRAVITY * t * t, rel=0.02)
    assert world.vel[0, 2] == pytest.approx(-GRAVITY * t, rel=0.01)


def test_forward_command_reaches_speed_within_two_seconds():
    env = make_env(straight_track(gates=((200.0, 0.0, 2.0, 0.0), (400.0, 0.0, 2.0, 0.0))), noise=False, max_distance=500.0)
    env.reset(seed=0)
    target = 10.0
    infos, term, _ = fly(env, [target / env.params.action.max_speed, 0, 0, 0], steps=40)  # 2 s
    assert not term
    speed = np.linalg.norm(env.agent_state().vel)
    assert speed == pytest.approx(target, rel=0.05)


def test_top_speed_and_speed_clipped_to_norm():
    env = make_env(straight_track(gates=((300.0, 0.0, 2.0, 0.0), (600.0, 0.0, 2.0, 0.0))), noise=False, max_distance=700.0)
    env.reset(seed=0)
    fly(env, [1, 0, 0, 0], steps=80)  # 4 s at full forward command
    v = env.agent_state().vel
    assert math.hypot(v[0], v[1]) >= 14.5  # the default max speed is 15 m/s
    # an all-axes command is clipped to the same speed norm, not sqrt(3) times it
    (vx, vy, vz), _ = env.command_from_action(np.array([1, 1, 1, 0], np.float32))
    assert math.sqrt(vx * vx + vy * vy + vz * vz) == pytest.approx(env.params.action.max_speed)


def test_tilt_and_motor_limits_hold_in_aggressive_manoeuvres():
    env = make_env(straight_track(gates=((300.0, 0.0, 20.0, 0.0), (600.0, 0.0, 20.0, 0.0)), start=(0.0, 0.0, 20.0, 0.0)),
                   noise=False, max_distance=700.0)
    env.reset(seed=0)
    max_tilt = math.radians(env.params.controller.max_tilt_deg)
    params: QuadrotorParams = env.params.drone
    for action in ([1, 0, 0, 0], [-1, 0, 0, 1], [0, 1, 0, -1], [0, -1, 0, 0]):
        for _ in range(15):
            env.step(np.asarray(action, np.float32))
            rot = env.agent_state().rot
            tilt = math.acos(max(-1.0, min(1.0, rot[8])))
            assert tilt <= max_tilt + math.radians(8)  # setpoint is limited; transients overshoot a little
            assert max(env.world.rpm) <= params.max_rpm + 1e-6
            assert min(env.world.rpm) >= 0.0


def test_wind_pushes_the_drone_downwind_and_the_controller_holds_it():
    calm = make_env(straight_track(), noise=False)
    windy = make_env(straight_track(), noise=False, world={"wind": {"enabled": True, "steady": [0.0, 6.0, 0.0], "gust_sigma": 0.0}})
    calm.reset(seed=0)
    windy.reset(seed=0)
    calm_infos, _, _ = fly(calm, [0, 0, 0, 0], steps=20)
    speeds = []
    for _ in range(300):  # 15 s
        windy.step(np.zeros(4, np.float32))
        speeds.append(windy.agent_state().vel[1])
    assert abs(calm_infos[-1]["position"][1]) < 1e-3
    assert max(speeds[:40]) > 0.1  # pushed downwind (+y) at first (0.19 m/s = drag / velocity gain)
    assert abs(speeds[-1]) < 0.02  # then the velocity loop's integrator cancels the drag of the wind
