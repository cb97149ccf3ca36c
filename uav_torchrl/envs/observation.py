"""The flight-state vector of the observation (``state`` key of docs/interfaces.md), in SI units, body frame."""

from __future__ import annotations

import numpy as np

from ..sim.quadrotor import DroneState
from ..sim.track import Gate


# the env parameters that set the state vector's layout: a policy only runs with the values it was trained with
LAYOUT_PARAMS = ("observed_gates",)


def state_vector(s: DroneState, last_action: np.ndarray, gates: list[Gate]) -> np.ndarray:
    """(13 + 6 * len(gates),) float32: v_body, gravity_body, body rates, last action, per gate (centre, normal)."""
    rot = np.asarray(s.rot).reshape(3, 3)  # body -> world; v @ rot maps world vectors into the body frame
    pos = np.asarray(s.pos)
    world = [s.vel]
    for g in gates:
        world += [g.centre - pos, g.normal]
    body = np.asarray(world) @ rot  # one product for all vectors
    head = np.concatenate([body[0], -rot[2], s.body_rates(), last_action])  # R^T (0, 0, -1) = -(row 2 of R)
    return np.concatenate([head, body[1:].ravel()]).astype(np.float32)
