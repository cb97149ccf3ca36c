"""The PyBullet race world: N copies of the race (ground, gates, the agent's drone, an optional rival) in
one physics client, stepped together.

Each copy ("env") lives in its own cell of a square grid, ``spacing`` metres apart: more than twice the
farthest a drone flies from its cell's origin plus the LiDAR's range (``GateRaceBatch`` sets it from the
field, the tracks, ``env.max_distance`` and the LiDAR), so nothing reaches across: no contact, no ray.
All copies share the ground plane. The grid is kept compact on purpose: a ray cast far from the
origin costs more (0.84 ms for 768 rays at the origin, 1.06 ms at 15 km here). ``step`` runs one control period for every env at once: for each physics substep
the controllers and motors of all flown drones are evaluated in one set of numpy operations
(``CascadedController``, ``Rotors``), each drone gets its wrench (two PyBullet calls), then one
``stepSimulation`` advances them all. ``cast`` traces every agent's LiDAR pattern in one ``rayTestBatch``
(chunked at PyBullet's batch limit). Positions handed out are local to each env's cell, so env ``e`` of a
batch sees the same numbers as a world of one env (to float rounding).

Built once; ``set_track`` moves (or, for other gate sizes, rebuilds) an env's gate bodies and
``reset_drone`` teleports drones (``sim/world_drones.py``), so a reset never reloads anything. ``set_obstacles`` builds an env's
obstacles of the episode (``sim/world_obstacles.py``). ``slot(e)`` is the per-env view that
the race logic (``envs/gate_race.py``) uses.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb

from .controller import CascadedController, ControllerGains
from .lidar import LABEL_BACKGROUND, LABEL_DRONE, LABEL_GATE, LABEL_NONE, LABEL_OBSTACLE, LidarParams, ray_directions
from .quadrotor import DroneState, QuadrotorParams, Rotors, create_drone_body, rotation_matrices
from .world_drones import DronePlacement
from .native import FLIGHT, FlightKernel
from .obstacles import Obstacle
from .world_obstacles import ObstacleBodies
from . import pybullet_rays
from .ray_batch import cast_segments, ray_segments
from .reach import may_touch
from .track import Track
from .wind import Gusts
from .world_params import StepResult, WorldParams


class RaceWorld(DronePlacement):
    """PyBullet DIRECT world of ``num_envs`` races; per env the agent (drone 0) and optionally a rival (1).

    ``spacing``: metres between env cells (see the module docstring).

    Drone ``k`` of env ``e`` has the global index ``e * drones_per_env + k`` in the state arrays: ``state``
    (D, 13) rows, viewed as ``pos`` (world frame), ``quat``, ``vel`` and ``omega`` (world frame), and ``rot``
    (D, 9) row-major.
    """

    def __init__(self, params: WorldParams, drone: QuadrotorParams, gains: ControllerGains, lidar: LidarParams,
                 tracks: Track | list[Track], with_rival: bool, num_envs: int = 1, spacing: float = 300.0):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        tracks = [tracks] * num_envs if isinstance(tracks, Track) else list(tracks)
        if len(tracks) != num_envs:
            raise ValueError(f"need one track per env: got {len(tracks)} tracks for num_envs={num_envs}")
        self.params, self.drone_params, self.lidar_params = params, drone, lidar
        self.num_envs = num_envs
        self.drones_per_env = 2 if with_rival else 1
        self.client = c = pb.connect(pb.DIRECT)
        self.physics_dt = 1.0 / params.physics_hz
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(self.physics_dt, physicsClientId=c)
        pb.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=c)
        self.ground_id = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c),
                                            physicsClientId=c)
        cell, columns = np.arange(num_envs), math.ceil(math.sqrt(num_envs))
        self.origins = np.stack([spacing * (cell % columns), spacing * (cell // columns), np.zeros(num_envs)], axis=1)
        self._origins = [tuple(o) for o in self.origins.tolist()]  # Python floats: PyBullet takes them fastest
        count = num_envs * self.drones_per_env
        colours = [(0.9, 0.2, 0.1, 1), (0.1, 0.3, 0.9, 1)]
        self.body_ids = [create_drone_body(c, drone, self.origins[d // self.drones_per_env] + (0, 0, 1),
                                           colours[d % self.drones_per_env]) for d in range(count)]
        self.env_of = np.arange(count) // self.drones_per_env
        self.rotors = Rotors(drone, self.physics_dt, count)
        self.controller = CascadedController(drone, gains, self.physics_dt, count)
        # one row per drone as PyBullet reports it: position, quaternion, velocity, angular velocity (world)
        self.state = np.zeros((count, 13))
        self.pos, self.quat, self.vel, self.omega = (self.state[:, a:b] for a, b in ((0, 3), (3, 7), (7, 10), (10, 13)))
        self.pos[:] = self.origins[self.env_of] + (0.0, 0.0, 1.0)
        self.quat[:, 3] = 1.0
        self.rot = rotation_matrices(self.quat)
        self._state_cache: dict[int, DroneState] = {}  # emptied whenever the state arrays change
        self.active = np.ones(count, bool)
        lib = FLIGHT.get()  # None: the numpy path (no compiler, or UAV_TORCHRL_NATIVE=0)
        self._kernel = lib and FlightKernel(lib, self.controller, self.rotors, self.rot, self.state)
        self.airborne = np.zeros(num_envs, bool)
        self.spawn_z = np.zeros(num_envs)
        self.wind = Gusts(params.wind, self.rotors.wind, self.drones_per_env)
        self.gate_ids: list[list[int]] = [[] for _ in range(num_envs)]
        self._gate_shape_size: list[float | None] = [None] * num_envs
        self._gate_shapes: dict[float, int] = {}
        self.tracks: list[Track | None] = [None] * num_envs
        self.gate_centres = np.full((num_envs, 1, 3), np.inf)  # padded with inf for tracks of fewer gates
        self.gate_radius = np.zeros(num_envs)
        self._dirs = ray_directions(lidar)
        self._near, self._far = self._dirs * lidar.range_min, self._dirs * lidar.range_max
        self._dirs32 = self._dirs.astype(np.float32)
        self._labels = np.zeros(1, np.int64)
        self.obstacle_bodies = ObstacleBodies(c, self.origins, self.physics_dt)
        self.obstacles, self.obstacle_ids = self.obstacle_bodies.layouts, self.obstacle_bodies.ids  # per env
        for e, track in enumerate(tracks):
            self.set_track(e, track)

    # ---- construction -------------------------------------------------------------------------
    def _gate_shape(self, size: float) -> int:
        if size not in self._gate_shapes:
            p = self.params
            w, d = p.gate_bar_width, p.gate_depth
            outer = size + 2 * w
            half_extents = [[d / 2, outer / 2, w / 2]] * 2 + [[d / 2, w / 2, size / 2]] * 2
            offsets = [[0, 0, (size + w) / 2], [0, 0, -(size + w) / 2], [0, (size + w) / 2, 0], [0, -(size + w) / 2, 0]]
            self._gate_shapes[size] = pb.createCollisionShapeArray(
                [pb.GEOM_BOX] * 4, halfExtents=half_extents, collisionFramePositions=offsets, physicsClientId=self.client
            )
        return self._gate_shapes[size]

    def set_track(self, e: int, track: Track) -> None:
        """Place env ``e``'s gates: bodies are moved when the count and sizes match, else rebuilt."""
        c = self.client
        sizes = {g.size for g in track.gates}
        reuse = len(self.gate_ids[e]) == len(track.gates) and sizes == {self._gate_shape_size[e]}
        if not reuse:
            for gid in self.gate_ids[e]:
                pb.removeBody(gid, physicsClientId=c)
            self.gate_ids[e] = [pb.createMultiBody(0, self._gate_shape(g.size), physicsClientId=c) for g in track.gates]
            self._gate_shape_size[e] = next(iter(sizes)) if len(sizes) == 1 else None
            self._relabel()
        ox, oy, oz = self.origins[e]
        for gid, g in zip(self.gate_ids[e], track.gates):
            quat = pb.getQuaternionFromEuler([0, 0, math.radians(g.yaw_deg)])
            pb.resetBasePositionAndOrientation(gid, [g.x + ox, g.y + oy, g.z + oz], quat, physicsClientId=c)
        self.tracks[e] = track
        centres = track.centres
        if centres.shape[0] > self.gate_centres.shape[1]:
            pad = np.full((self.num_envs, centres.shape[0] - self.gate_centres.shape[1], 3), np.inf)
            self.gate_centres = np.concatenate([self.gate_centres, pad], axis=1)
        self.gate_centres[e] = np.inf
        self.gate_centres[e, : centres.shape[0]] = centres
        w = self.params.gate_bar_width
        self.gate_radius[e] = max(math.hypot(g.size / 2 + w, g.size / 2 + w) for g in track.gates) + self.params.gate_depth

    def set_obstacles(self, e: int, layout: tuple[Obstacle, ...]) -> None:
        """Replace env ``e``'s obstacles with ``layout`` (race frame) and restart its obstacle clock."""
        self.obstacle_bodies.set(e, layout)
        self._relabel()

    def obstacle_positions(self, e: int) -> np.ndarray:
        """(M, 3) where env ``e``'s obstacles are now (race frame)."""
        return self.obstacle_bodies.positions(e)

    def _relabel(self) -> None:
        """The LiDAR's body id -> label table (index -1, PyBullet's "no hit", gives LABEL_NONE)."""
        gates = [gid for ids in self.gate_ids for gid in ids]
        obstacles = [oid for ids in self.obstacle_ids for oid in ids]
        table = np.full(max([self.ground_id, *self.body_ids, *gates, *obstacles]) + 2, LABEL_BACKGROUND, np.int64)
        table[gates] = LABEL_GATE
        table[obstacles] = LABEL_OBSTACLE
        table[self.body_ids] = LABEL_DRONE
        table[-1] = LABEL_NONE
        self._labels = table
        self._gate_set = set(gates)

    def label_of(self, body: int) -> int:
        return int(self._labels[body]) if 0 <= body < len(self._labels) - 1 else LABEL_BACKGROUND

    def slot(self, e: int):
        """Env ``e``'s ``WorldSlot`` (``sim/world_slot.py``)."""
        from .world_slot import WorldSlot

        return WorldSlot(self, e)

    # ---- drones -------------------------------------------------------------------------------
    def drone_state(self, d: int) -> DroneState:
        """Drone ``d``'s state in its env's local frame (built once per change of the state arrays)."""
        state = self._state_cache.get(d)
        if state is None:
            row = self.state[d].tolist()
            ox, oy, oz = self._origins[self.env_of[d]]
            pos = (row[0] - ox, row[1] - oy, row[2] - oz)
            state = DroneState(pos, tuple(row[3:7]), tuple(self.rot[d].tolist()), tuple(row[7:10]), tuple(row[10:13]))
            self._state_cache[d] = state
        return state

    def reset_wind(self, e: int, rng: np.random.Generator) -> None:
        self.wind.reset(e, rng)

    # ---- stepping -----------------------------------------------------------------------------
    def _agent_contact(self, e: int) -> int | None:
        for contact in pb.getContactPoints(bodyA=self.body_ids[e * self.drones_per_env], physicsClientId=self.client):
            if contact[2] == self.ground_id and not self.airborne[e]:
                continue
            return self.label_of(contact[2])
        return None

    def _read(self, idx, bodies: list[int], bound: tuple | None = None) -> None:
        """Refresh the state rows of drones ``idx`` (an index array or a slice; PyBullet bodies ``bodies``;
        ``bound``: the flight kernel's binding of them, if any) from PyBullet, in one (M, 13) conversion."""
        if not bodies:
            return
        c, pose, velocity = self.client, pb.getBasePositionAndOrientation, pb.getBaseVelocity
        rows = []
        for b in bodies:
            p, q = pose(b, physicsClientId=c)
            v, w = velocity(b, physicsClientId=c)
            rows.append(p + q + v + w)
        self.state[idx] = rows
        self._state_cache.clear()
        if bound is not None:
            self._kernel.rotations(bound)
        else:
            self.rot[idx] = rotation_matrices(self.quat[idx])

    def _body_state(self, d: int) -> tuple:
        """Drone ``d``'s body as PyBullet has it now: world position, quaternion, velocity, angular velocity."""
        pos, quat = pb.getBasePositionAndOrientation(self.body_ids[d], physicsClientId=self.client)
        vel, omega = pb.getBaseVelocity(self.body_ids[d], physicsClientId=self.client)
        return pos, quat, vel, omega

    def step(self, commands: np.ndarray, envs=None, rngs=None, replays=None, record: list | None = None) -> list[StepResult]:
        """Run one control period of the envs ``envs`` (default: all; the others stand still).

        ``commands`` (len(envs), drones_per_env, 4): per drone the world velocity setpoint (3) and yaw
        rate. ``rngs[j]`` advances env ``envs[j]``'s gusts (``None``: no gust step). ``replays[j] = (flight,
        first)`` moves that env's rival along a recorded ``RivalFlight`` from physics step ``first`` instead of
        flying it (``None``: flown, or parked). ``record`` (a list, one env only) receives the agent's
        ``DroneState`` after every substep. Returns one ``StepResult`` per env of ``envs``.
        """
        envs = np.arange(self.num_envs) if envs is None else np.asarray(envs, dtype=np.int64)
        n, per, k_sub = len(envs), self.drones_per_env, self.params.substeps
        commands = np.asarray(commands, dtype=np.float64).reshape(n, per, 4)
        replays = replays if replays is not None else [None] * n
        if rngs is not None:
            dt = 1.0 / self.params.control_hz
            for e, rng in zip(envs, rngs):
                if rng is not None:
                    self.wind.advance(int(e), rng, dt)
        drones = (envs[:, None] * per + np.arange(per)).ravel()
        replayed = np.zeros((n, per), bool)
        if per > 1:
            replayed[:, 1] = [r is not None for r in replays]
        flown = self.active[drones] & ~replayed.ravel()
        check, rival_near = may_touch(self, envs)
        takeoff_z = self.spawn_z[envs] + self.params.takeoff_height
        origins = self.origins[envs]
        paths = np.empty((k_sub + 1, n * per, 3))
        paths[0] = self.pos[drones]
        running = np.ones(n, bool)
        runs = np.full(n, k_sub)
        contacts: list[int | None] = [None] * n
        frozen: dict[int, list] = {}  # env position j -> its drones' states at the agent's contact
        c, bodies, apply_force, apply_torque, world_frame = self.client, self.body_ids, pb.applyExternalForce, \
            pb.applyExternalTorque, pb.WORLD_FRAME
        teleport = [j for j in range(n) if replays[j] is not None and rival_near[j] and self.active[drones[j * per + 1]]]
        to_check = np.flatnonzero(check).tolist()
        agents = drones[::per]
        climbing = not self.airborne[envs].all()
        flat_commands = commands.reshape(-1, 4)

        def flying():  # the drones flown (and their commands) while their env runs: recomputed after a contact
            sel = flown & np.repeat(running, per)
            idx = drones[sel]
            cmd = flat_commands[sel]
            bound = self._kernel.bind(idx, cmd) if self._kernel is not None else None
            bodies_flown = [bodies[d] for d in idx.tolist()]
            first, count = (int(idx[0]), len(idx)) if len(idx) else (0, 0)
            rows = slice(first, first + count) if count and int(idx[-1]) == first + count - 1 else idx
            return idx, rows, bodies_flown, cmd, bound

        idx, rows, idx_bodies, cmd, bound = flying()
        all_drones = slice(None) if n == self.num_envs else drones
        step_simulation = pb.stepSimulation
        with_obstacles = self.obstacle_bodies.any
        for k in range(k_sub):
            if idx_bodies:
                if bound is not None:
                    out = self._kernel.wrench(bound)
                else:
                    rpm = self.controller.compute(idx, self.rot[idx], self.vel[idx], self.omega[idx], cmd[:, :3], cmd[:, 3])
                    out = np.hstack([*self.rotors.wrench(idx, rpm, self.rot[idx], self.vel[idx]), self.pos[idx]])
                # WORLD_FRAME for both: PyBullet's LINK_FRAME torque on a base link is applied in the world frame
                for b, row in zip(idx_bodies, out.tolist()):
                    apply_force(b, -1, row[:3], row[6:], world_frame, physicsClientId=c)
                    apply_torque(b, -1, row[3:6], world_frame, physicsClientId=c)
            for j in teleport:
                if running[j]:
                    flight, first = replays[j]
                    self._teleport(int(envs[j]), flight, first + k)
            if with_obstacles:
                self.obstacle_bodies.advance(envs, running)
            step_simulation(physicsClientId=c)
            self._read(rows, idx_bodies, bound)
            paths[k + 1] = self.pos[all_drones]
            if frozen:
                for j in frozen:
                    paths[k + 1, j * per:(j + 1) * per] = paths[k, j * per:(j + 1) * per]
            if record is not None:
                record.append(self.drone_state(int(drones[0])))
            if climbing:
                self.airborne[envs] |= running & (self.pos[agents, 2] - origins[:, 2] > takeoff_z)
                climbing = not self.airborne[envs].all()
            hit = False
            for j in to_check:
                if running[j]:
                    contact = self._agent_contact(int(envs[j]))
                    if contact is not None:
                        contacts[j], running[j], runs[j], hit = contact, False, k + 1, True
                        ds = drones[j * per:(j + 1) * per]
                        frozen[j] = [(int(d), *self._body_state(int(d))) for d in ds if self.active[d]]
            if hit:
                if not running.any():
                    break
                idx, rows, idx_bodies, cmd, bound = flying()
        for states in frozen.values():  # the env as it was at the contact, for the LiDAR and the next step
            for d, pos, quat, vel, omega in states:
                self._place(d, np.asarray(pos), quat, vel, omega)
        results = []
        for j, e in enumerate(envs.tolist()):
            run = int(runs[j])
            local = paths[: run + 1, j * per:(j + 1) * per] - origins[j]
            rival_path = None
            if per > 1:
                if replays[j] is not None and self.active[drones[j * per + 1]]:
                    flight, first = replays[j]
                    if not rival_near[j]:  # out of reach: placed once, where the LiDAR will see it
                        self._teleport(e, flight, first + run)
                    self._set_recorded(e, flight, first + run)
                    rival_path = flight.positions[np.minimum(np.arange(first, first + run + 1), flight.steps - 1)]
                else:
                    rival_path = local[:, 1]
            results.append(StepResult(local[:, 0], rival_path, contacts[j], run))
        return results

    def rival_hit_gate(self, e: int) -> bool:
        """Whether env ``e``'s live rival touches a gate or an obstacle (its flight then ends)."""
        d = e * self.drones_per_env + 1
        if self.drones_per_env < 2 or not self.active[d]:
            return False
        return any(ct[2] in self._gate_set or self._labels[ct[2]] == LABEL_OBSTACLE
                   for ct in pb.getContactPoints(bodyA=self.body_ids[d], physicsClientId=self.client))

    # ---- sensing ------------------------------------------------------------------------------
    def cast(self, envs=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every agent of ``envs``' LiDAR pattern from its pose, in one ``rayTestBatch`` (chunked).

        Out: hit distances (E, R) in metres (``inf`` for misses), hit labels (E, R) (``LABEL_NONE`` for
        misses) and hit body ids (E, R) (-1 for misses).
        """
        envs = np.arange(self.num_envs) if envs is None else np.asarray(envs, dtype=np.int64)
        body, frac = cast_segments(self.client, *self.ray_segments(envs))
        body, frac = body.reshape(len(envs), -1), frac.reshape(len(envs), -1)
        lo, hi = self.lidar_params.range_min, self.lidar_params.range_max
        dist = np.where(body >= 0, lo + frac * (hi - lo), np.inf)
        return dist, self._labels[body], body

    def ray_segments(self, envs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The world start and end points (E * R, 3) of the agents' LiDAR rays of ``envs``."""
        agents = envs * self.drones_per_env
        return ray_segments(self._near, self._far, self.rot[agents], self.pos[agents])

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pybullet_rays.release(self.client)
            pb.disconnect(self.client)
        self.client = None
