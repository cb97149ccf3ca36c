"""Reward terms of the gate race, each weighted by ``conf/reward/*.yaml`` and reported by name."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..sim.track import Gate

TERMS = ("progress", "gate_pass", "gate_potential", "crash", "lost", "time", "smoothness")


@dataclass
class RewardParams:
    """Weights (a term is off at 0) and the shape of the potential field near the gate frame."""

    progress: float = 1.0  # per metre the distance to the next gate centre shrinks (the seed paper's term)
    gate_pass: float = 2.0  # per gate passed in order
    gate_potential: float = 1.0  # peak penalty at the gate frame
    crash: float = 10.0  # on collision (gate, ground, rival)
    lost: float = 10.0  # on termination beyond env.max_distance from the next gate
    time: float = 0.0  # per second of flight
    smoothness: float = 0.0  # per squared change of the normalised action
    potential_margin: float = 0.5  # m: the field fades to zero this far from the frame, in the gate plane
    potential_depth: float = 1.0  # m: and with this scale away from the gate plane

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise ValueError(f"reward.{f.name} must be finite, got {value}")
        if self.potential_margin <= 0 or self.potential_depth <= 0:
            raise ValueError(
                f"reward.potential_margin and potential_depth must be > 0, got {self.potential_margin}, {self.potential_depth}"
            )


def frame_proximity(pos: np.ndarray, gate: Gate, bar_width: float, margin: float, depth: float) -> float:
    """In [0, 1]: 1 on the gate frame, fading with in-plane distance to the frame and with distance to the plane."""
    q = pos - gate.centre
    d_plane = float(q @ gate.normal)
    u, v = abs(float(q @ gate.lateral)), abs(float(q[2]))
    inside = 0.5 * gate.size - max(u, v)  # > 0 inside the opening: distance to the inner edge
    if inside > 0:
        gap = inside
    else:  # beyond the inner edge: on the bar, or past its outer edge
        gap = max(0.0, -inside - bar_width)
    return math.exp(-((d_plane / depth) ** 2)) * max(0.0, 1.0 - gap / margin)


def reward_terms(
    w: RewardParams,
    progress_m: float,
    gates_passed: int,
    proximity: float,
    crashed: bool,
    lost: bool,
    dt: float,
    action_delta: np.ndarray,
) -> dict[str, float]:
    """Weighted terms of one step; the reward is their sum."""
    return {
        "progress": w.progress * progress_m,
        "gate_pass": w.gate_pass * gates_passed,
        "gate_potential": -w.gate_potential * proximity,
        "crash": -w.crash if crashed else 0.0,
        "lost": -w.lost if lost else 0.0,
        "time": -w.time * dt,
        "smoothness": -w.smoothness * float(action_delta @ action_delta),
    }
