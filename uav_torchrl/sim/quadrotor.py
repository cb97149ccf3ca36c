"""Quadrotor rigid bodies in PyBullet driven by four motor speeds each (vectorised over drones).

Physics: each motor i spins at ``rpm_i`` (first-order lag towards its command) and produces a thrust
``KF * rpm_i**2`` along body z at its rotor and a reaction torque ``+-KM * rpm_i**2`` about body z.
The four rotor forces are summed into one body wrench (collective thrust + roll/pitch/yaw torques), which
is the same rigid-body effect as four point forces at the arms and costs two PyBullet calls instead of
five. ``Rotors`` computes that wrench for every drone of a world in one set of numpy operations. Linear drag acts on the air-relative velocity in the body frame. PyBullet integrates the rest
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


def create_drone_body(client: int, params: QuadrotorParams, position, rgba=(0.1, 0.1, 0.1, 1)) -> int:
    """A box body with the drone's mass and inertia, and no PyBullet damping (our drag model is the only
    one: PyBullet's defaults, 0.04, would bias free fall and hover)."""
    half = [0.5 * s for s in params.body_size]
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=client)
    body = pb.createMultiBody(baseMass=params.mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                              basePosition=list(position), physicsClientId=client)
    pb.changeDynamics(body, -1, localInertiaDiagonal=list(params.inertia), linearDamping=0.0, angularDamping=0.0,
                      physicsClientId=client)
    return body


def rotation_matrices(quats: np.ndarray) -> np.ndarray:
    """(D, 9) row-major body-to-world matrices of (D, 4) quaternions (x, y, z, w), as Bullet computes them."""
    x, y, z, w = quats.T
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    return np.stack([1.0 - (yy + zz), xy - wz, xz + wy,
                     xy + wz, 1.0 - (xx + zz), yz - wx,
                     xz - wy, yz + wx, 1.0 - (xx + yy)], axis=1)


class Rotors:
    """The motors of ``count`` identical drones, vectorised over drones.

    In: per physics step, the indices of the drones flown, their motor speed commands (M, 4) rpm, body
    rotations (M, 9) and velocities (M, 3). Out: each one's world-frame force (rotor thrust + linear drag
    on the air-relative velocity, body frame) and torque (M, 3). The motor lag state ``rpm`` (count, 4),
    the air velocity ``wind`` (count, 3) and ``last_thrust`` (count,) live here.
    """

    def __init__(self, params: QuadrotorParams, physics_dt: float, count: int):
        self.params = params
        rows = params.allocation_matrix()
        self._kf = float(rows[0][0])
        self._rows = [tuple(float(v) for v in row) for row in rows[1:]]
        self._alpha = 1.0 - math.exp(-physics_dt / params.motor_time_constant)
        self._max_rpm = params.max_rpm
        self.rpm = np.zeros((count, 4))
        self.wind = np.zeros((count, 3))
        self.last_thrust = np.zeros(count)

    def reset(self, index: int, spinning: bool) -> None:
        self.rpm[index] = self.params.hover_rpm if spinning else 0.0
        self.last_thrust[index] = self.params.weight if spinning else 0.0

    def wrench(self, idx: np.ndarray, rpm_cmd: np.ndarray, rot: np.ndarray, vel: np.ndarray):
        rpm = self.rpm[idx]
        rpm += self._alpha * (np.clip(rpm_cmd, 0.0, self._max_rpm) - rpm)
        self.rpm[idx] = rpm
        w0, w1, w2, w3 = (rpm * rpm).T
        thrust = self._kf * (w0 + w1 + w2 + w3)
        tx, ty, tz = (r[0] * w0 + r[1] * w1 + r[2] * w2 + r[3] * w3 for r in self._rows)
        self.last_thrust[idx] = thrust
        r = rot.T
        air = (vel - self.wind[idx]).T
        # air velocity in the body frame, then body-frame drag + thrust, rotated back to the world
        bx = r[0] * air[0] + r[3] * air[1] + r[6] * air[2]
        by = r[1] * air[0] + r[4] * air[1] + r[7] * air[2]
        bz = r[2] * air[0] + r[5] * air[1] + r[8] * air[2]
        p = self.params
        fx, fy, fz = -p.drag_xy * bx, -p.drag_xy * by, thrust - p.drag_z * bz
        force = np.stack([r[0] * fx + r[1] * fy + r[2] * fz, r[3] * fx + r[4] * fy + r[5] * fz,
                          r[6] * fx + r[7] * fy + r[8] * fz], axis=1)
        torque = np.stack([r[0] * tx + r[1] * ty + r[2] * tz, r[3] * tx + r[4] * ty + r[5] * tz,
                           r[6] * tx + r[7] * ty + r[8] * tz], axis=1)
        return force, torque
