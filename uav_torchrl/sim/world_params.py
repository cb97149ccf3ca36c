"""The race world's parameters (rates, geometry, wind) and what one control period returns."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np


@dataclass
class WindParams:
    """Steady wind plus gusts (an Ornstein-Uhlenbeck process per axis), off by default."""

    enabled: bool = False
    steady: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, world frame
    gust_sigma: float = 1.0  # m/s, stationary std of the gusts
    gust_time_constant: float = 2.0  # s

    def __post_init__(self) -> None:
        if len(self.steady) != 3 or not all(math.isfinite(v) for v in self.steady):
            raise ValueError(f"env.world.wind.steady must be 3 finite numbers (m/s), got {list(self.steady)}")
        if not (math.isfinite(self.gust_sigma) and self.gust_sigma >= 0):
            raise ValueError(f"env.world.wind.gust_sigma must be a finite number >= 0, got {self.gust_sigma}")
        if not (math.isfinite(self.gust_time_constant) and self.gust_time_constant > 0):
            raise ValueError(f"env.world.wind.gust_time_constant must be > 0 (s), got {self.gust_time_constant}")


@dataclass
class WorldParams:
    """Simulation rates and static geometry."""

    physics_hz: int = 240
    control_hz: int = 20
    field_size: tuple[float, float] = (105.0, 68.0)  # football pitch, m
    gate_bar_width: float = 0.15  # m, frame bar cross-section in the gate plane
    gate_depth: float = 0.15  # m, frame thickness along the flight direction
    takeoff_height: float = 0.5  # m above spawn: ground contact counts as a crash once this was reached
    wind: WindParams = field(default_factory=WindParams)

    def __post_init__(self) -> None:
        if self.physics_hz <= 0 or self.control_hz <= 0 or self.physics_hz % self.control_hz:
            raise ValueError(
                f"physics_hz ({self.physics_hz}) must be a positive multiple of control_hz ({self.control_hz})"
            )
        if len(self.field_size) != 2 or not all(math.isfinite(v) and v > 0 for v in self.field_size):
            raise ValueError(f"env.world.field_size must be [length, width] > 0 (m), got {list(self.field_size)}")
        for name in ("gate_bar_width", "gate_depth", "takeoff_height"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"env.world.{name} must be > 0 (m), got {value}")

    @property
    def substeps(self) -> int:
        return self.physics_hz // self.control_hz


class StepResult(NamedTuple):
    """One env's control period: positions at every physics substep boundary ((K+1, 3) per drone, local
    frame) and the agent's first contact."""

    agent_positions: np.ndarray
    rival_positions: np.ndarray | None
    contact: int | None  # label of what the agent hit (LABEL_GATE, LABEL_DRONE, LABEL_BACKGROUND), or None
    substeps_run: int
