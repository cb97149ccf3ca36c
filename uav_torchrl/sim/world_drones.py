"""Placing the race world's drones: spawn, park and unpark them, and pose a replayed rival.

``DronePlacement`` is a part of ``RaceWorld`` (``sim/world.py``), kept apart because it is the one job
that teleports bodies instead of stepping them: it writes both PyBullet's body and the world's state
arrays (``pos``, ``quat``, ``vel``, ``omega``, ``rot``), so the two never disagree after a reset.
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from .quadrotor import rotation_matrices

PARK_LOCAL = (0.0, 0.0, -50.0)  # where a drone that left the race waits: under its cell's ground, out of every ray


class DronePlacement:
    """Teleporting drones of a ``RaceWorld`` (which provides the client, bodies, state arrays, rotors and
    controller): ``reset_drone`` spawns drone ``k`` of env ``e`` at rest, ``park_drone`` takes it out of the
    race, ``unpark_all`` brings an env's parked drones back; ``_teleport``/``_set_recorded`` pose a replayed
    rival from its recorded flight (in PyBullet, and in the state arrays)."""

    def _place(self, d: int, pos_world, quat, vel, omega) -> None:
        pb.resetBasePositionAndOrientation(self.body_ids[d], list(pos_world), list(quat), physicsClientId=self.client)
        pb.resetBaseVelocity(self.body_ids[d], list(vel), list(omega), physicsClientId=self.client)
        self.pos[d], self.quat[d], self.vel[d], self.omega[d] = pos_world, quat, vel, omega
        self.rot[d] = rotation_matrices(self.quat[d : d + 1])[0]
        self._state_cache.clear()

    def reset_drone(self, e: int, k: int, pos, yaw: float, spinning: bool) -> None:
        d = e * self.drones_per_env + k
        quat = pb.getQuaternionFromEuler([0.0, 0.0, yaw])
        self._place(d, np.asarray(pos, float) + self.origins[e], quat, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self.rotors.reset(d, spinning)
        self.controller.reset(d, yaw)
        self.active[d] = True
        if k == 0:
            self.spawn_z[e] = float(pos[2])
            self.airborne[e] = spinning

    def park_drone(self, e: int, k: int) -> None:
        """Take a drone out of the race: moved far outside the field, inside its own cell, and made static."""
        d = e * self.drones_per_env + k
        far = np.asarray(PARK_LOCAL) + (10.0 * k, 0.0, 0.0) + self.origins[e]
        self._place(d, far, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self.rotors.reset(d, False)
        pb.changeDynamics(self.body_ids[d], -1, mass=0.0, physicsClientId=self.client)
        self.active[d] = False

    def unpark_all(self, e: int) -> None:
        p = self.drone_params
        for d in range(e * self.drones_per_env, (e + 1) * self.drones_per_env):
            if not self.active[d]:
                pb.changeDynamics(self.body_ids[d], -1, mass=p.mass, physicsClientId=self.client)
                pb.changeDynamics(self.body_ids[d], -1, localInertiaDiagonal=list(p.inertia), physicsClientId=self.client)
                self.active[d] = True

    def _teleport(self, e: int, flight, index: int) -> None:
        pos, quat, vel, omega = flight.pose(index)
        ox, oy, oz = self._origins[e]
        body = self.body_ids[e * self.drones_per_env + 1]
        pb.resetBasePositionAndOrientation(body, (pos[0] + ox, pos[1] + oy, pos[2] + oz), quat, physicsClientId=self.client)
        pb.resetBaseVelocity(body, vel, omega, physicsClientId=self.client)

    def _set_recorded(self, e: int, flight, index: int) -> None:
        pos, quat, vel, omega = flight.pose(index)
        d = e * self.drones_per_env + 1
        self.pos[d], self.quat[d], self.vel[d], self.omega[d] = np.add(pos, self.origins[e]), quat, vel, omega
        self.rot[d] = np.asarray(pb.getMatrixFromQuaternion(quat))
        self._state_cache.clear()
