"""The flight-state vector of the observation (``state`` key of docs/interfaces.md), in SI units.

Two frames (``env.state_frame``), the same layout (13 + 6 * observed gates):

- ``body`` (the default, what the shipped policies read): velocity, the gravity direction, and per gate its
  centre and flight direction, all in the body frame;
- ``heading``: the same vectors in the heading frame (world frame turned by the yaw alone), the frame the
  action's velocity command is given in, and the body's z axis (thrust direction) in that frame in place
  of the gravity direction. "Fly at the gate" is then a linear map from observation to action; in the body
  frame a pitched drone sees the gate ahead "above" it and the policy has to undo the tilt first.

Body rates and the last action are the same in both.
"""

from __future__ import annotations

import numpy as np

from ..sim.quadrotor import DroneState
from ..sim.track import Gate

STATE_FRAMES = ("body", "heading")

# the env parameters that set the state vector's meaning, and their value in checkpoints saved before the
# parameter existed: a policy only runs with the values it was trained with
LAYOUT_PARAMS = {"observed_gates": 2, "state_frame": "body"}


def state_vector(s: DroneState, last_action: np.ndarray, gates: list[Gate], frame: str = "body") -> np.ndarray:
    """(13 + 6 * len(gates),) float32: velocity, gravity direction (body) or body z axis (heading), body
    rates, last action, per gate (centre relative to the drone, flight direction)."""
    rot = np.asarray(s.rot).reshape(3, 3)  # body -> world; v @ rot maps world vectors into the body frame
    pos = np.asarray(s.pos)
    world = [s.vel]
    for g in gates:
        world += [g.centre - pos, g.normal]
    if frame == "body":
        vectors = np.asarray(world) @ rot  # one product for all vectors
        attitude = -rot[2]  # R^T (0, 0, -1) = -(row 2 of R)
    else:
        c, s_ = rot[0, 0], rot[1, 0]  # the body x axis in the world; its horizontal direction is the heading
        norm = np.hypot(c, s_)
        c, s_ = (c / norm, s_ / norm) if norm > 1e-9 else (1.0, 0.0)
        heading = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])  # heading -> world
        vectors = np.asarray(world) @ heading
        attitude = rot[:, 2] @ heading
    head = np.concatenate([vectors[0], attitude, s.body_rates(), last_action])
    return np.concatenate([head, vectors[1:].ravel()]).astype(np.float32)
