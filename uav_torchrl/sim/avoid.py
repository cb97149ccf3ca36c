"""A reactive filter on a velocity command: keep clear of what moves over the next two seconds.

The planner's timed crossings (``sim/detour.py``) plan once, at the reset, to fly a moving obstacle's sweep
where its schedule will find it away: the line depends on the lap's clock, which a student that sees the
sphere for a few scans cannot read. This filter decides at every control step from the next ``horizon_s``
only: each moving obstacle's path over it (its schedule: ``predict="schedule"``, privileged like every
teacher here; or ``"constant_velocity"`` from where it is and how it moves now, what consecutive scans
show) and the other movers' (the rival, at constant velocity). If the command would come within
``margin_m`` of one, it is replaced by the fastest slower command along the same line that keeps clear
(let it pass: the line to the next gate is kept), else by the least change of velocity among the command
turned by up to 60 degrees and slowed (a velocity-obstacle search), else by the candidate that stays
farthest. The drone is taken to change velocity at ``accel``, not at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .obstacles import Obstacle

MOVING = ("timed", "reactive")  # how the planner meets moving obstacles (envs/baseline.py: BaselinePolicy)
PREDICTIONS = ("schedule", "constant_velocity")
TURNS_DEG = (0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0)
SPEED_FACTORS = (1.0, 0.75, 0.5, 0.25, 0.0)


@dataclass(frozen=True)
class AvoidParams:
    """The filter's settings: ``horizon_s`` looked ahead, ``margin_m`` kept between the drone's centre and a
    mover's surface, ``samples`` times checked over the horizon, ``accel`` (m/s^2) at which the drone is
    taken to reach a candidate velocity, ``predict`` how a moving obstacle's path is foreseen."""

    horizon_s: float = 2.0
    margin_m: float = 0.8
    samples: int = 20
    accel: float = 7.0
    predict: str = "schedule"

    def __post_init__(self) -> None:
        if not (self.horizon_s > 0 and self.margin_m > 0 and self.samples >= 2 and self.accel > 0):
            raise ValueError(f"avoidance needs horizon_s > 0, margin_m > 0, samples >= 2, accel > 0; got "
                             f"{self.horizon_s}, {self.margin_m}, {self.samples}, {self.accel}")
        if self.predict not in PREDICTIONS:
            raise ValueError(f"avoidance predict must be one of {PREDICTIONS}, got {self.predict!r}")


def candidates(command: np.ndarray) -> np.ndarray:
    """(K, 3) the command turned by each of ``TURNS_DEG`` about the vertical, for each of ``SPEED_FACTORS``:
    row ``k * len(TURNS_DEG)`` is the command slowed by ``SPEED_FACTORS[k]`` (row 0 the command itself)."""
    angles = np.radians(np.asarray(TURNS_DEG))
    c, s = np.cos(angles), np.sin(angles)
    rows = [np.stack([k * (c * command[0] - s * command[1]), k * (s * command[0] + c * command[1]),
                      np.full_like(c, k * command[2])], axis=1) for k in SPEED_FACTORS]
    return np.concatenate(rows)


def flown(position: np.ndarray, velocity: np.ndarray, cands: np.ndarray, taus: np.ndarray, accel: float) -> np.ndarray:
    """(K, T, 3) where the drone is at the times ``taus`` if it goes from ``velocity`` to each candidate
    velocity at ``accel`` (a linear ramp, then the candidate)."""
    dv = cands - velocity[None]  # (K, 3)
    ramp = np.linalg.norm(dv, axis=1, keepdims=True) / accel  # (K, 1) s to reach the candidate
    during = np.minimum(taus[None, :], ramp)  # (K, T) s spent changing
    lag = during - 0.5 * during ** 2 / np.maximum(ramp, 1e-9)  # (K, T) s of the change not yet flown
    return position[None, None] + cands[:, None] * taus[None, :, None] - dv[:, None] * lag[..., None]


def avoid_moving(position: np.ndarray, velocity: np.ndarray, command: np.ndarray, t: float,
                 obstacles: tuple[Obstacle, ...], others: tuple = (), turns: bool = True,
                 params: AvoidParams | None = None) -> np.ndarray:
    """The world velocity (3,) to fly instead of ``command`` (3,), from ``position`` (3,) at ``velocity``
    (3,) at episode time ``t``, among ``obstacles`` (the static ones are the path's business and ignored)
    and ``others``: ``(position, velocity, radius)`` of other movers. ``turns=False`` only slows (near a
    gate, where a turn meets its frame)."""
    params = params or AvoidParams()
    moving = [ob for ob in obstacles if ob.moves]
    command = np.asarray(command, float)
    if not moving and not others:
        return command
    taus = np.linspace(params.horizon_s / params.samples, params.horizon_s, params.samples)  # (T,)
    if params.predict == "schedule":
        paths = [ob.positions(t + taus) for ob in moving]
    else:
        dt = 0.05
        paths = [ob.position(t) + (ob.position(t + dt) - ob.position(t - dt)) / (2 * dt) * taus[:, None]
                 for ob in moving]
    paths += [np.asarray(p, float) + np.asarray(v, float) * taus[:, None] for p, v, _ in others]
    reach = np.array([ob.radius for ob in moving] + [r for _, _, r in others]) + params.margin_m  # (M,)
    cands = candidates(command)
    drone = flown(np.asarray(position, float), np.asarray(velocity, float), cands, taus, params.accel)
    gap = np.linalg.norm(drone[:, None] - np.stack(paths)[None], axis=-1) - reach[None, :, None]  # (K, M, T)
    worst = gap.min(axis=(1, 2))  # (K,)
    slowed = np.arange(0, len(cands), len(TURNS_DEG))  # the command at 1, 0.75, ..., 0 of its speed
    for k in slowed:
        if worst[k] >= 0:
            return cands[k]
    if not turns:
        return cands[slowed[int(np.argmax(worst[slowed]))]]
    free = np.flatnonzero(worst >= 0)
    if free.size:
        return cands[free[np.argmin(np.linalg.norm(cands[free] - command, axis=1))]]
    return cands[int(np.argmax(worst))]
