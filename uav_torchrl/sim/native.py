"""The flight stack in C (``_flight.c``): controller, motors and rotor wrench of every flown drone in one call;
and the baseline planner's speed profile (two sequential passes over a path's samples).

At 240 Hz the controller and motors run 12 times per control step for every drone. As numpy operations on
arrays of a few drones they cost ~150 small operations at ~1-6 us each, more than the old per-drone
Python floats; one C call costs a few microseconds for any number of drones. Built and cached like the
transforms' kernels (``transforms.NativeLibrary``: ``cc`` on first use, ``UAV_TORCHRL_NATIVE=0``
or a failed build falls back to the numpy path of ``CascadedController.compute`` and ``Rotors.wrench``,
which the tests compare it with).
"""

from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

from transforms import NativeLibrary

from .controller import CascadedController
from .quadrotor import GRAVITY, Rotors


def _declare(lib: ctypes.CDLL) -> None:
    i64, ptr = ctypes.c_int64, ctypes.c_void_p
    lib.flight_step.argtypes = [i64] + [ptr] * 11
    lib.flight_step.restype = None
    lib.quat_to_rot.argtypes = [i64, ptr, ptr, ptr]
    lib.quat_to_rot.restype = None
    lib.speed_profile.argtypes = [i64, ptr, ptr, ptr, ctypes.c_double]
    lib.speed_profile.restype = None


FLIGHT = NativeLibrary(Path(__file__).with_name("_flight.c"), _declare, "uav_torchrl.sim")


class FlightKernel:
    """Binds the C flight stack to one world's state arrays (their addresses are taken once: the arrays
    are updated in place and must not be replaced).

    ``state`` is the world's (D, 13) rows (position, quaternion, velocity, angular velocity). ``bind(idx, cmd)``
    prepares drones ``idx`` (M,) int64 and their commands (M, 4) float64 (rebound when the set of flown
    drones changes); ``wrench(bound)`` -> (M, 9) force, torque, position; ``rotations(bound)`` recomputes
    ``rot[idx]`` from the quaternions.
    """

    def __init__(self, lib: ctypes.CDLL, controller: CascadedController, rotors: Rotors, rot: np.ndarray,
                 state: np.ndarray):
        self.lib = lib
        c, p = controller, rotors.params
        self._k = np.ascontiguousarray(
            [GRAVITY, *c._k, c._tan_tilt, c.dt, rotors._alpha, rotors._max_rpm, rotors._kf, p.drag_xy, p.drag_z,
             *np.ravel(rotors._rows), *np.ravel(c._mixer)], dtype=np.float64)
        arrays = (rot, state, c.integral, c.yaw_setpoint, rotors.rpm, rotors.wind, rotors.last_thrust)
        for a in arrays:
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError("flight state arrays must be C-contiguous float64")
        self._keep = arrays  # the addresses below stay valid as long as these arrays live
        self._out = np.empty((rot.shape[0], 9))
        rot_p, state_p, integral_p, yaw_p, rpm_p, wind_p, thrust_p = (ctypes.c_void_p(a.ctypes.data) for a in arrays)
        k_p, out_p = ctypes.c_void_p(self._k.ctypes.data), ctypes.c_void_p(self._out.ctypes.data)
        self._state_args = (rot_p, state_p)
        self._out_args = (integral_p, yaw_p, rpm_p, wind_p, thrust_p, k_p, out_p)
        self._rot_args = (state_p, rot_p)

    def bind(self, idx: np.ndarray, cmd: np.ndarray) -> tuple:
        """The call arguments for drones ``idx`` and commands ``cmd`` (kept alive by the returned tuple)."""
        idx, cmd = np.ascontiguousarray(idx, dtype=np.int64), np.ascontiguousarray(cmd, dtype=np.float64)
        return idx, cmd, ctypes.c_void_p(idx.ctypes.data), ctypes.c_void_p(cmd.ctypes.data)

    def wrench(self, bound: tuple) -> np.ndarray:
        """(M, 9) rows of the drones of ``bind(idx, cmd)``: world force (3), torque (3) and position (3, where
        the force applies); a view of a buffer the next call reuses."""
        idx, _, idx_p, cmd_p = bound
        self.lib.flight_step(len(idx), idx_p, *self._state_args, cmd_p, *self._out_args)
        return self._out[: len(idx)]

    def rotations(self, bound: tuple) -> None:
        """``rot[idx] = `` the rotation matrices of the quaternions in ``state[idx]`` for the drones of ``bind``."""
        self.lib.quat_to_rot(len(bound[0]), bound[2], *self._rot_args)


def speed_profile(v: np.ndarray, ds: np.ndarray, curvature: np.ndarray, max_accel: float) -> bool:
    """The planner's forward (acceleration) and backward (braking) passes over ``v`` in place, in C
    (``TimedPath``); False where the library is not available (the caller runs its Python loops)."""
    lib = FLIGHT.get()
    if lib is None:
        return False
    arrays = [np.ascontiguousarray(a, dtype=np.float64) for a in (ds, curvature)]
    if v.dtype != np.float64 or not v.flags.c_contiguous:
        raise ValueError("speed_profile: v must be C-contiguous float64 (it is changed in place)")
    lib.speed_profile(len(v), ctypes.c_void_p(v.ctypes.data), *(ctypes.c_void_p(a.ctypes.data) for a in arrays),
                      float(max_accel))
    return True
