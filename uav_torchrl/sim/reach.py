"""Which envs' agents can touch something within one control period (the contact queries' shortcut)."""

from __future__ import annotations

import numpy as np


def may_touch(world, envs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per env of ``envs``: can its agent touch anything / its rival within one control period?

    Contact queries are skipped where the agent cannot touch anything, and a replayed rival that it
    cannot reach is placed once per period (for the LiDAR) instead of at every substep. Conservative: the
    agent's reach is its speed plus full-thrust acceleration over the period plus its body radius, and
    each gate's and obstacle's bounding sphere is tested (a moving obstacle's holds its whole sweep) (the rival's with its own reach).
    """
    dt = 1.0 / world.params.control_hz
    p = world.drone_params
    margin = 0.5 * p.thrust_to_weight * 9.81 * dt * dt + p.collision_radius + 0.05
    agents = envs * world.drones_per_env
    vel = world.vel[agents]
    r = np.sqrt(np.einsum("ij,ij->i", vel, vel)) * dt + margin
    pos = world.pos[agents] - world.origins[envs]
    rival = np.zeros(len(envs), bool)
    if world.drones_per_env > 1:
        rivals = agents + 1
        gap, rv = world.pos[agents] - world.pos[rivals], world.vel[rivals]
        reach = np.sqrt(np.einsum("ij,ij->i", rv, rv)) * dt + margin
        rival = world.active[rivals] & (np.einsum("ij,ij->i", gap, gap) < (r + reach) ** 2)
    ground = world.airborne[envs] & (pos[:, 2] - r < 0.0)
    to_gates = world.gate_centres[envs] - pos[:, None]
    gates = np.einsum("egi,egi->eg", to_gates, to_gates).min(axis=1) < (r + world.gate_radius[envs]) ** 2
    to_obstacles = world.obstacle_bodies.centres[envs] - pos[:, None]
    near = np.einsum("egi,egi->eg", to_obstacles, to_obstacles) < (r[:, None] + world.obstacle_bodies.radius[envs]) ** 2
    return rival | ground | gates | near.any(axis=1), rival
