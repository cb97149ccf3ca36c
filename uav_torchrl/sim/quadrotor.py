"""A quadrotor rigid body in PyBullet driven by four motor speeds.

Physics: each motor i spins at ``rpm_i`` (first-order lag towards its command) and produces a thrust
``KF * rpm_i**2`` along body z at its rotor and a reaction torque ``+-KM * rpm_i**2`` about body z.
The four rotor forces are summed into one body wrench (collective thrust + roll/pitch/yaw torques), which
is the same rigid-body effect as four point forces at the arms and costs two PyBullet calls instead of
five. Linear drag acts on the air-relative velocity in the body frame. PyBullet integrates the rest
(gravity, contacts) at the physics rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pybullet as pb

GRAVITY = 9.81


@dataclass
class QuadrotorParams:
    """Physical parameters of the racing quadrotor (defaults: a 0.8 kg 5-inch racer)."""

    mass: float = 0.8  # kg
    arm_length: float = 0.109  # m, centre to rotor
    inertia: tuple[float, float, float] = (3.5e-3, 3.5e-3, 6.0e-3)  # kg m^2, body principal axes
    kf: float = 8.47e-9  # N / rpm^2
    km: float = 2.12e-10  # N m / rpm^2
    thrust_to_weight: float = 4.2  # max collective thrust / weight, fixes the max motor speed
    motor_time_constant: float = 0.02  # s, first-order motor lag
    drag_xy: float = 0.10  # N / (m/s), body-frame linear drag
    drag_z: float = 0.15  # N / (m/s)
    body_size: tuple[float, float, float] = (0.30, 0.30, 0.08)  # m, collision box

    def __post_init__(self) -> None:
        for name in ("mass", "arm_length", "kf", "km", "thrust_to_weight", "motor_time_constant"):
            if not getattr(self, name) > 0:
                raise ValueError(f"quadrotor.{name} must be > 0, got {getattr(self, name)!r}")
        if self.thrust_to_weight <= 1.0:
            raise ValueError(f"quadrotor.thrust_to_weight must be > 1 to fly, got {self.thrust_to_weight}")
        if any(i <= 0 for i in self.inertia) or len(self.inertia) != 3:
            raise ValueError(f"quadrotor.inertia must be 3 positive values, got {self.inertia!r}")

    @property
    def weight(self) -> float:
        return self.mass * GRAVITY

    @property
    def max_rpm(self) -> float:
        return math.sqrt(self.thrust_to_weight * self.weight / (4.0 * self.kf))

    @property
    def hover_rpm(self) -> float:
        return math.sqrt(self.weight / (4.0 * self.kf))

    @property
    def collision_radius(self) -> float:
        """Radius of the sphere around the body box (for drone-to-drone checks)."""
        return 0.5 * math.hypot(self.body_size[0], self.body_size[1])

    def allocation_matrix(self) -> np.ndarray:
        """Map rpm^2 of the four motors (X layout, 45/135/225/315 deg) to (thrust, tau_x, tau_y, tau_z)."""
        angles = np.deg2rad([45.0, 135.0, 225.0, 315.0])
        x = self.arm_length * np.cos(angles)
        y = self.arm_length * np.sin(angles)
        spin = np.array([1.0, -1.0, 1.0, -1.0])
        return np.stack([np.full(4, self.kf), self.kf * y, -self.kf * x, self.km * spin])


class DroneState(NamedTuple):
    """World-frame state read from PyBullet. ``rot`` is the row-major body-to-world matrix (9 floats)."""

    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]  # x, y, z, w
    rot: tuple[float, ...]
    vel: tuple[float, float, float]
    omega: tuple[float, float, float]  # world frame

    @property
    def yaw(self) -> float:
        return math.atan2(self.rot[3], self.rot[0])

    def body_rates(self) -> tuple[float, float, float]:
        r, w = self.rot, self.omega
        return (
            r[0] * w[0] + r[3] * w[1] + r[6] * w[2],
            r[1] * w[0] + r[4] * w[1] + r[7] * w[2],
            r[2] * w[0] + r[5] * w[1] + r[8] * w[2],
        )


class Quadrotor:
    """One drone body in a PyBullet client.

    In: motor speed commands (rpm, 4 values) per physics step. Out: its ``DroneState``. The motor lag
    state lives here; ``reset`` teleports the body (no URDF reload).
    """

    def __init__(self, client: int, params: QuadrotorParams, physics_dt: float, rgba=(0.1, 0.1, 0.1, 1)):
        self.client = client
        self.params = params
        self.physics_dt = physics_dt
        half = [0.5 * s for s in params.body_size]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=client)
        self.body_id = pb.createMultiBody(
            baseMass=params.mass,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=[0, 0, 1],
            physicsClientId=client,
        )
        # Our drag model is the only damping: PyBullet's defaults (0.04) would bias free fall and hover.
        pb.changeDynamics(
            self.body_id,
            -1,
            localInertiaDiagonal=list(params.inertia),
            linearDamping=0.0,
            angularDamping=0.0,
            physicsClientId=client,
        )
        self._alloc = params.allocation_matrix()
        self._alloc_rows = tuple(tuple(float(v) for v in row) for row in self._alloc)
        self._motor_alpha = 1.0 - math.exp(-physics_dt / params.motor_time_constant)
        self._max_rpm = params.max_rpm
        self.rpm = [0.0, 0.0, 0.0, 0.0]
        self.wind = (0.0, 0.0, 0.0)
        self.last_thrust = 0.0

    def reset(self, pos, yaw: float, vel=(0.0, 0.0, 0.0), spinning: bool = False) -> None:
        quat = pb.getQuaternionFromEuler([0.0, 0.0, yaw])
        pb.resetBasePositionAndOrientation(self.body_id, list(pos), quat, physicsClientId=self.client)
        pb.resetBaseVelocity(self.body_id, list(vel), [0.0, 0.0, 0.0], physicsClientId=self.client)
        self.rpm = [self.params.hover_rpm if spinning else 0.0] * 4
        self.last_thrust = self.params.weight if spinning else 0.0

    def read_state(self) -> DroneState:
        c = self.client
        pos, quat = pb.getBasePositionAndOrientation(self.body_id, physicsClientId=c)
        vel, omega = pb.getBaseVelocity(self.body_id, physicsClientId=c)
        return DroneState(pos, quat, pb.getMatrixFromQuaternion(quat), vel, omega)

    def apply_motor_commands(self, rpm_cmd, state: DroneState) -> None:
        """Advance the motor lag by one physics step and apply the resulting wrench and drag."""
        a, top = self._motor_alpha, self._max_rpm
        rpm = self.rpm
        for i in range(4):
            cmd = min(max(rpm_cmd[i], 0.0), top)
            rpm[i] += a * (cmd - rpm[i])
        w2 = [r * r for r in rpm]
        rows = self._alloc_rows
        thrust = rows[0][0] * (w2[0] + w2[1] + w2[2] + w2[3])
        tx = rows[1][0] * w2[0] + rows[1][1] * w2[1] + rows[1][2] * w2[2] + rows[1][3] * w2[3]
        ty = rows[2][0] * w2[0] + rows[2][1] * w2[1] + rows[2][2] * w2[2] + rows[2][3] * w2[3]
        tz = rows[3][0] * w2[0] + rows[3][1] * w2[1] + rows[3][2] * w2[2] + rows[3][3] * w2[3]
        self.last_thrust = thrust

        r = state.rot
        v, wind = state.vel, self.wind
        ax, ay, az = v[0] - wind[0], v[1] - wind[1], v[2] - wind[2]
        # air velocity in the body frame, then body-frame drag + thrust, rotated back to the world
        bx = r[0] * ax + r[3] * ay + r[6] * az
        by = r[1] * ax + r[4] * ay + r[7] * az
        bz = r[2] * ax + r[5] * ay + r[8] * az
        fx, fy, fz = -self.params.drag_xy * bx, -self.params.drag_xy * by, thrust - self.params.drag_z * bz
        force = (
            r[0] * fx + r[1] * fy + r[2] * fz,
            r[3] * fx + r[4] * fy + r[5] * fz,
            r[6] * fx + r[7] * fy + r[8] * fz,
        )
        torque = (
            r[0] * tx + r[1] * ty + r[2] * tz,
            r[3] * tx + r[4] * ty + r[5] * tz,
            r[6] * tx + r[7] * ty + r[8] * tz,
        )
        c = self.client
        # WORLD_FRAME for both: PyBullet's LINK_FRAME torque on a base link is applied in the world frame.
        pb.applyExternalForce(self.body_id, -1, force, state.pos, pb.WORLD_FRAME, physicsClientId=c)
        pb.applyExternalTorque(self.body_id, -1, torque, pb.WORLD_FRAME, physicsClientId=c)
