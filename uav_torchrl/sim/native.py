"""The flight stack in C (``_flight.c``): controller, motors and rotor wrench of every flown drone in one call.

At 240 Hz the controller and motors run 12 times per control step for every drone. As numpy operations on
arrays of a few drones they cost ~150 small operations at ~1-6 us each, more than the old per-drone
Python floats; one C call costs a few microseconds for any number of drones. Built and cached like the
transforms' kernels (``transforms._native.NativeLibrary``: ``cc`` on first use, ``UAV_TORCHRL_NATIVE=0``
or a failed build falls back to the numpy path of ``CascadedController.compute`` and ``Rotors.wrench``,
which the tests compare it with).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from transforms._native import NativeLibrary

from .controller import CascadedController
from .quadrotor import GRAVITY, Rotors


def _declare(lib: ctypes.CDLL) -> None:
    i64, ptr = ctypes.c_int64, ctypes.c_void_p
    lib.flight_step.argtypes = [i64] + [ptr] * 13
    lib.flight_step.restype = None
    lib.quat_to_rot.argtypes = [i64, ptr, ptr, ptr]
    lib.quat_to_rot.restype = None


FLIGHT = NativeLibrary(Path(__file__).with_name("_flight.c"), _declare, "uav_torchrl.sim")


class FlightKernel:
    """Binds the C flight stack to one world's state arrays (their addresses are taken once: the arrays
    are updated in place and must not be replaced).

    ``bind(idx, cmd)`` prepares drones ``idx`` (M,) int64 and their commands (M, 4) float64 (rebound when the
    set of flown drones changes); ``wrench(bound)`` -> force, torque (M, 3) each; ``rotations(bound)``
    recomputes ``rot[idx]`` from ``quat[idx]``.
    """

    def __init__(self, lib: ctypes.CDLL, controller: CascadedController, rotors: Rotors, rot: np.ndarray,
                 vel: np.ndarray, omega: np.ndarray, quat: np.ndarray):
        self.lib = lib
        c, p = controller, rotors.params
        self._k = np.ascontiguousarray(
            [GRAVITY, *c._k, c._tan_tilt, c.dt, rotors._alpha, rotors._max_rpm, rotors._kf, p.drag_xy, p.drag_z,
             *np.ravel(rotors._rows), *np.ravel(c._mixer)], dtype=np.float64)
        arrays = (rot, vel, omega, c.integral, c.yaw_setpoint, rotors.rpm, rotors.wind, rotors.last_thrust, quat)
        for a in arrays:
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError("flight state arrays must be C-contiguous float64")
        self._keep = arrays  # the addresses below stay valid as long as these arrays live
        count = rot.shape[0]
        self._force, self._torque = np.empty((count, 3)), np.empty((count, 3))
        rot_p, vel_p, omega_p, integral_p, yaw_p, rpm_p, wind_p, thrust_p, quat_p = (
            ctypes.c_void_p(a.ctypes.data) for a in arrays)
        k_p, force_p, torque_p = (ctypes.c_void_p(a.ctypes.data) for a in (self._k, self._force, self._torque))
        self._state_args = (rot_p, vel_p, omega_p)
        self._out_args = (integral_p, yaw_p, rpm_p, wind_p, thrust_p, k_p, force_p, torque_p)
        self._quat_rot = (quat_p, rot_p)

    def bind(self, idx: np.ndarray, cmd: np.ndarray) -> tuple:
        """The call arguments for drones ``idx`` and commands ``cmd`` (kept alive by the returned tuple)."""
        idx, cmd = np.ascontiguousarray(idx, dtype=np.int64), np.ascontiguousarray(cmd, dtype=np.float64)
        return idx, cmd, ctypes.c_void_p(idx.ctypes.data), ctypes.c_void_p(cmd.ctypes.data)

    def wrench(self, bound: tuple) -> tuple[np.ndarray, np.ndarray]:
        """Force and torque (M, 3) of the drones of ``bind(idx, cmd)`` (views of buffers the next call reuses)."""
        idx, _, idx_p, cmd_p = bound
        m = len(idx)
        self.lib.flight_step(m, idx_p, *self._state_args, cmd_p, *self._out_args)
        return self._force[:m], self._torque[:m]

    def rotations(self, bound: tuple) -> None:
        """``rot[idx] = `` the rotation matrices of ``quat[idx]`` for the drones of ``bind``."""
        self.lib.quat_to_rot(len(bound[0]), bound[2], *self._quat_rot)
