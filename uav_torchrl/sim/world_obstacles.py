"""``ObstacleBodies``: every env's obstacles of the episode as PyBullet bodies in a ``RaceWorld``.

Static obstacles are bodies of mass 0; the moving ones are placed at every physics substep along their
sweep by their env's obstacle clock (seconds since the layout was placed), all of them computed in one set
of numpy operations. Collision shapes are made once per kind and size (layouts draw sizes on a 5 cm grid).
``centres`` / ``radius`` (E, M) are bounding spheres (padded with inf / 0) for the contact shortcut
(``sim/reach.py``).
"""

from __future__ import annotations

import numpy as np
import pybullet as pb

from .obstacles import Obstacle, sweep_fraction


class ObstacleBodies:
    """In: the PyBullet ``client``, the env cells' ``origins`` (E, 3) and the physics step ``dt``."""

    def __init__(self, client: int, origins: np.ndarray, dt: float):
        self.client, self.origins, self.dt = client, origins, dt
        n = len(origins)
        self.layouts: list[tuple[Obstacle, ...]] = [() for _ in range(n)]
        self.ids: list[list[int]] = [[] for _ in range(n)]
        self.clock = np.zeros(n)
        self.centres = np.full((n, 1, 3), np.inf)
        self.radius = np.zeros((n, 1))
        self._shapes: dict[tuple, int] = {}
        self._set_moving()

    def _shape(self, ob: Obstacle) -> int:
        key = (ob.shape, *np.round(ob.half_extents, 3).tolist())
        if key not in self._shapes:
            c, half = self.client, [float(v) for v in ob.half_extents]
            if ob.shape == "pillar":
                shape = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=half[0], height=2 * half[2], physicsClientId=c)
            elif ob.shape == "sphere":
                shape = pb.createCollisionShape(pb.GEOM_SPHERE, radius=half[0], physicsClientId=c)
            else:
                shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
            self._shapes[key] = shape
        return self._shapes[key]

    def set(self, e: int, layout: tuple[Obstacle, ...]) -> None:
        """Replace env ``e``'s obstacles with ``layout`` (race frame) and restart its clock."""
        c = self.client
        for body in self.ids[e]:
            pb.removeBody(body, physicsClientId=c)
        self.ids[e] = [pb.createMultiBody(0, self._shape(ob), basePosition=[float(v) for v in ob.position(0.0) + self.origins[e]],
                                          baseOrientation=pb.getQuaternionFromEuler([0.0, 0.0, ob.yaw]), physicsClientId=c)
                       for ob in layout]
        self.layouts[e] = tuple(layout)
        self.clock[e] = 0.0
        m = max(len(lay) for lay in self.layouts)
        if m > self.centres.shape[1]:
            grow = m - self.centres.shape[1]
            self.centres = np.concatenate([self.centres, np.full((len(self.origins), grow, 3), np.inf)], 1)
            self.radius = np.concatenate([self.radius, np.zeros((len(self.origins), grow))], 1)
        self.centres[e], self.radius[e] = np.inf, 0.0
        for i, ob in enumerate(layout):
            self.centres[e, i], self.radius[e, i] = ob.centre, ob.bounding_radius()
        self._set_moving()

    def _set_moving(self) -> None:
        """The moving obstacles of every env as arrays (env, world centre, sweep axis, period, phase, law)."""
        moving = [(e, body, ob) for e, (ids, lay) in enumerate(zip(self.ids, self.layouts))
                  for body, ob in zip(ids, lay) if ob.moves]
        self._bodies = [body for _, body, _ in moving]
        self._env = np.array([e for e, _, _ in moving], np.int64)
        self._centre = np.array([ob.centre + self.origins[e] for e, _, ob in moving]).reshape(-1, 3)
        self._axis = np.array([ob.amplitude * ob.sweep for _, _, ob in moving]).reshape(-1, 3)
        self._period = np.array([ob.period for _, _, ob in moving])
        self._phase = np.array([ob.phase for _, _, ob in moving])
        self._periodic = np.array([ob.motion == "periodic" for _, _, ob in moving], bool)

    @property
    def any(self) -> bool:
        return any(self.layouts)

    def advance(self, envs: np.ndarray, running: np.ndarray) -> None:
        """One physics substep for the running envs of ``envs``: their clocks, and their moving obstacles placed."""
        stepping = envs[running]
        self.clock[stepping] += self.dt
        if not self._bodies:
            return
        on = np.isin(self._env, stepping)
        if not on.any():
            return
        u = (self.clock[self._env[on]] / self._period[on] + self._phase[on]) % 1.0
        positions = self._centre[on] + sweep_fraction(u, self._periodic[on])[:, None] * self._axis[on]
        c, still = self.client, (0.0, 0.0, 0.0, 1.0)
        for body, pos in zip((b for b, o in zip(self._bodies, on) if o), positions.tolist()):
            pb.resetBasePositionAndOrientation(body, pos, still, physicsClientId=c)

    def positions(self, e: int) -> np.ndarray:
        """(M, 3) where env ``e``'s obstacles are now (race frame)."""
        t = self.clock[e]
        return np.array([ob.position(t) for ob in self.layouts[e]]).reshape(-1, 3)
