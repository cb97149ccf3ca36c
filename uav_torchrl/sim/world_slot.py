"""``WorldSlot``: one env of a ``RaceWorld``, seen as a world of one race."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .quadrotor import DroneState
from .track import Track
from .world_params import StepResult

if TYPE_CHECKING:
    from .world import RaceWorld


class WorldSlot:
    """One env of a ``RaceWorld``, with the interface of a world of one race (what ``GateRaceEnv`` uses).

    ``state(k)`` is drone ``k``'s ``DroneState`` (local frame), ``active[k]`` whether it races. ``step``
    runs one control period of this env alone (only for a world of one env: in a batch the batch steps).
    """

    def __init__(self, world: RaceWorld, e: int):
        self.world, self.e = world, e
        self.params, self.physics_dt, self.client = world.params, world.physics_dt, world.client
        self.num_drones = world.drones_per_env
        self.first = e * world.drones_per_env

    def state(self, k: int = 0) -> DroneState:
        return self.world.drone_state(self.first + k)

    @property
    def active(self) -> list[bool]:
        return self.world.active[self.first:self.first + self.num_drones].tolist()

    @property
    def gate_ids(self) -> list[int]:
        return self.world.gate_ids[self.e]

    @property
    def airborne(self) -> bool:
        return bool(self.world.airborne[self.e])

    @property
    def rpm(self) -> np.ndarray:
        """The agent's motor speeds (4,)."""
        return self.world.rotors.rpm[self.first]

    @property
    def last_thrust(self) -> float:
        return float(self.world.rotors.last_thrust[self.first])

    def set_track(self, track: Track) -> None:
        self.world.set_track(self.e, track)

    def reset_drone(self, k: int, pos, yaw: float, spinning: bool) -> None:
        self.world.reset_drone(self.e, k, pos, yaw, spinning)

    def park_drone(self, k: int) -> None:
        self.world.park_drone(self.e, k)

    def unpark_all(self) -> None:
        self.world.unpark_all(self.e)

    def set_obstacles(self, layout) -> None:
        self.world.set_obstacles(self.e, layout)

    @property
    def obstacles(self) -> tuple:
        """This episode's obstacles (``sim/obstacles.py``)."""
        return self.world.obstacles[self.e]

    def obstacle_positions(self) -> np.ndarray:
        return self.world.obstacle_positions(self.e)

    def reset_wind(self, rng: np.random.Generator) -> None:
        self.world.reset_wind(self.e, rng)

    def rival_hit_gate(self) -> bool:
        return self.world.rival_hit_gate(self.e)

    def cast(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        dist, labels, body = self.world.cast([self.e])
        return dist[0], labels[0], body[0]

    def step(self, commands, rng: np.random.Generator | None = None, replay=None, record: list | None = None) -> StepResult:
        if self.world.num_envs != 1:
            raise RuntimeError("WorldSlot.step steps a world of one env; a batch is stepped by RaceWorld.step")
        return self.world.step(np.asarray(commands, float)[None], [self.e], [rng], [replay], record=record)[0]
