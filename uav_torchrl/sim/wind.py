"""Wind on the drones of a world: a steady part plus gusts (an Ornstein-Uhlenbeck process per axis and drone)."""

from __future__ import annotations

import math

import numpy as np

from .world_params import WindParams


class Gusts:
    """The air velocity of every drone of a world, env by env.

    In: ``WindParams``, the (D, 3) array it writes the air velocity into (the motors' ``wind``) and the
    number of drones per env. ``reset(e, rng)`` draws env ``e``'s gusts from their stationary law;
    ``advance(e, rng, dt)`` moves them on by ``dt`` seconds. Draws come from the env's own generator.
    """

    def __init__(self, params: WindParams, air: np.ndarray, per_env: int):
        self.params, self.air, self.per_env = params, air, per_env
        self.gust = np.zeros_like(air)

    def _drones(self, e: int) -> slice:
        return slice(e * self.per_env, (e + 1) * self.per_env)

    def _apply(self, drones: slice) -> None:
        p = self.params
        self.air[drones] = (np.asarray(p.steady, float) + self.gust[drones]) if p.enabled else 0.0

    def reset(self, e: int, rng: np.random.Generator) -> None:
        p, drones = self.params, self._drones(e)
        self.gust[drones] = rng.normal(0.0, p.gust_sigma, (self.per_env, 3)) if p.enabled else 0.0
        self._apply(drones)

    def advance(self, e: int, rng: np.random.Generator, dt: float) -> None:
        p = self.params
        if not p.enabled or p.gust_sigma <= 0:
            return
        a, drones = math.exp(-dt / p.gust_time_constant), self._drones(e)
        self.gust[drones] = a * self.gust[drones] + p.gust_sigma * math.sqrt(1 - a * a) * rng.standard_normal(
            (self.per_env, 3))
        self._apply(drones)
