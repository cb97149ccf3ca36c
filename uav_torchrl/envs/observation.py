"""The flight-state vector of the observation (DESIGN.md's ``state`` key), in SI units, body frame."""

from __future__ import annotations

import numpy as np

from ..sim.quadrotor import DroneState
from ..sim.track import Gate


def state_vector(s: DroneState, last_action: np.ndarray, gates: list[Gate]) -> np.ndarray:
    """(13 + 6 * len(gates),) float32: v_body, gravity_body, body rates, last action, per gate (centre, normal)."""
    rot = np.asarray(s.rot).reshape(3, 3)  # body -> world; rot.T maps world vectors into the body frame
    pos = np.asarray(s.pos)
    parts = [
        rot.T @ np.asarray(s.vel),
        -rot[2],  # R^T (0, 0, -1) is minus the third row of R
        np.asarray(s.body_rates()),
        last_action,
    ]
    for g in gates:
        parts.append(rot.T @ (g.centre - pos))
        parts.append(rot.T @ g.normal)
    return np.concatenate(parts).astype(np.float32)
