"""Cascaded flight controller: velocity -> attitude + collective thrust -> body torques -> motor speeds.

It runs at the physics rate. Input per call: a world-frame velocity setpoint and a yaw-rate setpoint;
output: four motor speed commands (rpm). Loops:

1. velocity PI -> desired acceleration, limited in tilt (the thrust vector stays within ``max_tilt_deg``
   of vertical) and in collective thrust (the motors' maximum);
2. geometric attitude error (Lee et al. 2010) on the desired thrust direction and the integrated yaw
   setpoint -> desired body rates;
3. body-rate P loop -> angular acceleration -> torques (with the gyroscopic term);
4. mixer: inverse of the X-layout allocation matrix, clipped to [0, max rpm].

Vectorised over the drones of a world: one set of numpy operations per physics step serves all of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .quadrotor import GRAVITY, QuadrotorParams


@dataclass
class ControllerGains:
    """Gains and limits of the cascaded controller."""

    velocity_p: float = 4.0  # 1/s, horizontal
    velocity_i: float = 1.0  # 1/s^2
    vertical_p: float = 5.0  # 1/s
    attitude_p: float = 12.0  # (rad/s) / rad, roll and pitch
    yaw_p: float = 4.0  # (rad/s) / rad
    rate_p: float = 30.0  # (rad/s^2) / (rad/s)
    yaw_rate_p: float = 10.0
    max_tilt_deg: float = 60.0
    max_body_rate: float = 8.0  # rad/s, roll/pitch rate setpoint limit
    integral_limit: float = 3.0  # m/s^2

    def __post_init__(self) -> None:
        for name in ("velocity_p", "velocity_i", "vertical_p", "attitude_p", "yaw_p", "rate_p", "yaw_rate_p",
                     "max_body_rate", "integral_limit"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"controller.{name} must be a finite number >= 0, got {value}")
        if not 0.0 < self.max_tilt_deg < 89.0:
            raise ValueError(f"controller.max_tilt_deg must be in (0, 89), got {self.max_tilt_deg}")


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class CascadedController:
    """Velocity-tracking controller for ``count`` drones, vectorised over drones (see module docstring).

    ``compute(idx, rot, vel, omega, v_des, yaw_rate)``: for the drones ``idx`` (M,), their row-major
    rotations (M, 9), world velocities and angular velocities (M, 3), world velocity setpoints (M, 3) and
    yaw-rate setpoints (M,), returns (M, 4) rpm commands. ``reset(index, yaw)`` clears one drone's
    integrator and sets its yaw setpoint.
    """

    def __init__(self, params: QuadrotorParams, gains: ControllerGains, physics_dt: float, count: int = 1):
        self.params = params
        self.gains = gains
        self.dt = physics_dt
        self._tan_tilt = math.tan(math.radians(gains.max_tilt_deg))
        self._max_thrust = params.thrust_to_weight * params.weight
        inv = np.linalg.inv(params.allocation_matrix())
        self._mixer = tuple(tuple(float(v) for v in row) for row in inv)
        jx, jy, jz = (float(j) for j in params.inertia)
        self._k = (
            params.mass, gains.velocity_p, gains.vertical_p, gains.velocity_i * physics_dt, gains.integral_limit,
            params.drag_xy, params.drag_z, 0.1 * params.weight, self._max_thrust, self._max_thrust**2,
            0.5 * gains.attitude_p, 0.5 * gains.yaw_p, gains.max_body_rate,
            jx * gains.rate_p, jy * gains.rate_p, jz * gains.yaw_rate_p, jz - jy, jx - jz, jy - jx,
        )
        self.yaw_setpoint = np.zeros(count)
        self.integral = np.zeros((count, 3))

    def reset(self, index: int, yaw: float) -> None:
        self.yaw_setpoint[index] = yaw
        self.integral[index] = 0.0

    def compute(self, idx: np.ndarray, rot: np.ndarray, vel: np.ndarray, omega: np.ndarray, v_des: np.ndarray,
                yaw_rate_des: np.ndarray) -> np.ndarray:
        m, kv, kvz, ki, lim, dxy, dz, fz_min, f_max, f_max2, katt, kyaw, mr, kx, ky, kz, cx_, cy_, cz_ = self._k
        v, r, w = vel.T, rot.T, omega.T  # r[3*i + j] = R[i][j]; body axes are the columns
        # 1. velocity loop -> desired force (world), with drag feed-forward
        ex, ey, ez = (v_des - vel).T
        it = self.integral[idx]
        fx = m * (kv * ex + it[:, 0]) + dxy * v[0]
        fy = m * (kv * ey + it[:, 1]) + dxy * v[1]
        fz_raw = m * (kvz * ez + it[:, 2] + GRAVITY) + dz * v[2]
        fz = np.clip(fz_raw, fz_min, f_max)
        horiz = np.hypot(fx, fy)
        max_horiz = np.minimum(fz * self._tan_tilt, np.sqrt(np.maximum(f_max2 - fz * fz, 0.0)))
        saturated = horiz > max_horiz
        scale = np.where(saturated, max_horiz / np.where(saturated, horiz, 1.0), 1.0)
        fx, fy = fx * scale, fy * scale
        # conditional integration (anti-windup): no integrating while the thrust vector is at its limits
        free = ~saturated
        it[free, 0] = np.clip(it[free, 0] + ki * ex[free], -lim, lim)
        it[free, 1] = np.clip(it[free, 1] + ki * ey[free], -lim, lim)
        inside = fz == fz_raw
        it[inside, 2] = np.clip(it[inside, 2] + ki * ez[inside], -lim, lim)
        self.integral[idx] = it
        norm = np.sqrt(fx * fx + fy * fy + fz * fz)
        zx, zy, zz = fx / norm, fy / norm, fz / norm

        # 2. desired attitude from thrust direction and yaw setpoint
        yaw = np.arctan2(r[3], r[0])
        setpoint = _wrap(self.yaw_setpoint[idx] + yaw_rate_des * self.dt)
        lag = _wrap(setpoint - yaw)
        far = np.abs(lag) > 0.5  # keep the setpoint within reach (anti-windup)
        setpoint = np.where(far, _wrap(yaw + np.copysign(0.5, lag)), setpoint)
        self.yaw_setpoint[idx] = setpoint
        cx, cy = np.cos(setpoint), np.sin(setpoint)
        # y_d = z_d x c / |.|, x_d = y_d x z_d, with c = (cx, cy, 0)
        yx, yy, yz = -zz * cy, zz * cx, zx * cy - zy * cx
        n = np.sqrt(yx * yx + yy * yy + yz * yz)
        yx, yy, yz = yx / n, yy / n, yz / n
        xx, xy, xz = yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx

        # e_R = 0.5 * vee(M - M^T) with M = R_d^T R, M[i][j] = x_d[i]-th column of R_d . column j of R
        m21 = zx * r[1] + zy * r[4] + zz * r[7]
        m12 = yx * r[2] + yy * r[5] + yz * r[8]
        m02 = xx * r[2] + xy * r[5] + xz * r[8]
        m20 = zx * r[0] + zy * r[3] + zz * r[6]
        m10 = yx * r[0] + yy * r[3] + yz * r[6]
        m01 = xx * r[1] + xy * r[4] + xz * r[7]
        wdx = np.clip(-katt * (m21 - m12), -mr, mr)
        wdy = np.clip(-katt * (m02 - m20), -mr, mr)
        wdz = -kyaw * (m10 - m01) + yaw_rate_des

        # 3. rate loop -> torques (body rates = R^T omega_world), with the gyroscopic term
        wx = r[0] * w[0] + r[3] * w[1] + r[6] * w[2]
        wy = r[1] * w[0] + r[4] * w[1] + r[7] * w[2]
        wz = r[2] * w[0] + r[5] * w[1] + r[8] * w[2]
        tx = kx * (wdx - wx) + cx_ * wy * wz
        ty = ky * (wdy - wy) + cy_ * wz * wx
        tz = kz * (wdz - wz) + cz_ * wx * wy

        # collective thrust: project the desired force on the current body z axis
        thrust = np.clip(fx * r[2] + fy * r[5] + fz * r[8], 0.0, f_max)

        # 4. mixer -> rpm (rpm^2 clipped at 0: propellers do not reverse)
        w2 = np.stack([row[0] * thrust + row[1] * tx + row[2] * ty + row[3] * tz for row in self._mixer], axis=1)
        return np.sqrt(np.maximum(w2, 0.0))
