"""The PyBullet race world: ground, gates, the agent's drone and an optional rival, stepped together.

Built once; ``set_track`` moves (or, for a new gate size, rebuilds) the gate bodies and ``reset_drone``
teleports drones, so a reset never reloads anything. ``step`` runs one control period: for each physics
substep every drone's controller turns its velocity command into motor speeds, then PyBullet steps and
the agent's contacts are checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pybullet as pb

from .controller import CascadedController, ControllerGains
from .lidar import LABEL_BACKGROUND, LABEL_DRONE, LABEL_GATE, Lidar, LidarParams
from .quadrotor import DroneState, Quadrotor, QuadrotorParams
from .track import Track


@dataclass
class WindParams:
    """Steady wind plus gusts (an Ornstein-Uhlenbeck process per axis), off by default."""

    enabled: bool = False
    steady: tuple[float, float, float] = (0.0, 0.0, 0.0)  # m/s, world frame
    gust_sigma: float = 1.0  # m/s, stationary std of the gusts
    gust_time_constant: float = 2.0  # s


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

    @property
    def substeps(self) -> int:
        return self.physics_hz // self.control_hz


class StepResult(NamedTuple):
    """Positions at every physics substep boundary ((K+1, 3) per drone) and the agent's first contact."""

    agent_positions: np.ndarray
    rival_positions: np.ndarray | None
    contact: int | None  # label of what the agent hit (LABEL_GATE, LABEL_DRONE, LABEL_BACKGROUND), or None
    substeps_run: int


class RaceWorld:
    """PyBullet DIRECT world with gates, ground, the agent drone (index 0) and an optional rival (index 1)."""

    def __init__(
        self,
        params: WorldParams,
        drone: QuadrotorParams,
        gains: ControllerGains,
        lidar: LidarParams,
        track: Track,
        with_rival: bool,
    ):
        self.params = params
        self.client = pb.connect(pb.DIRECT)
        c = self.client
        self.physics_dt = 1.0 / params.physics_hz
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(self.physics_dt, physicsClientId=c)
        pb.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=c)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=c)
        self.ground_id = pb.createMultiBody(0, plane, physicsClientId=c)
        self.drones = [Quadrotor(c, drone, self.physics_dt, rgba=(0.9, 0.2, 0.1, 1))]
        if with_rival:
            self.drones.append(Quadrotor(c, drone, self.physics_dt, rgba=(0.1, 0.3, 0.9, 1)))
        self.controllers = [CascadedController(drone, gains, self.physics_dt) for _ in self.drones]
        self.gate_ids: list[int] = []
        self._gate_shape_size: float | None = None
        self.track: Track | None = None
        self.lidar = Lidar(c, lidar, {})
        self.set_track(track)
        self.states: list[DroneState] = [d.read_state() for d in self.drones]
        self.active = [True] * len(self.drones)
        self.airborne = False
        self._spawn_z = 0.0
        self._gust = np.zeros((len(self.drones), 3))

    # ---- construction -------------------------------------------------------------------------
    def _gate_shape(self, size: float) -> int:
        p, c = self.params, self.client
        w, d = p.gate_bar_width, p.gate_depth
        outer = size + 2 * w
        half_extents = [[d / 2, outer / 2, w / 2]] * 2 + [[d / 2, w / 2, size / 2]] * 2
        offsets = [[0, 0, (size + w) / 2], [0, 0, -(size + w) / 2], [0, (size + w) / 2, 0], [0, -(size + w) / 2, 0]]
        return pb.createCollisionShapeArray(
            [pb.GEOM_BOX] * 4, halfExtents=half_extents, collisionFramePositions=offsets, physicsClientId=c
        )

    def set_track(self, track: Track) -> None:
        """Place the track's gates: bodies are moved when the count and sizes match, else rebuilt."""
        c = self.client
        sizes = {g.size for g in track.gates}
        reuse = len(self.gate_ids) == len(track.gates) and sizes == {self._gate_shape_size}
        if not reuse:
            for gid in self.gate_ids:
                pb.removeBody(gid, physicsClientId=c)
            shapes = {s: self._gate_shape(s) for s in sizes}
            self.gate_ids = [pb.createMultiBody(0, shapes[g.size], physicsClientId=c) for g in track.gates]
            self._gate_shape_size = next(iter(sizes)) if len(sizes) == 1 else None
        for gid, g in zip(self.gate_ids, track.gates):
            quat = pb.getQuaternionFromEuler([0, 0, math.radians(g.yaw_deg)])
            pb.resetBasePositionAndOrientation(gid, [g.x, g.y, g.z], quat, physicsClientId=c)
        self.track = track
        self._gate_centres = track.centres
        w = self.params.gate_bar_width
        self._gate_radius = max(math.hypot(g.size / 2 + w, g.size / 2 + w) for g in track.gates) + self.params.gate_depth
        labels = {self.ground_id: LABEL_BACKGROUND}
        labels.update({gid: LABEL_GATE for gid in self.gate_ids})
        labels.update({d.body_id: LABEL_DRONE for d in self.drones})
        self.lidar.set_labels(labels)
        self._label_of_body = labels

    # ---- episode ------------------------------------------------------------------------------
    def reset_drone(self, index: int, pos, yaw: float, spinning: bool) -> None:
        self.drones[index].reset(pos, yaw, spinning=spinning)
        self.controllers[index].reset(yaw)
        self.states[index] = self.drones[index].read_state()
        self.active[index] = True
        if index == 0:
            self._spawn_z = float(pos[2])
            self.airborne = spinning

    def park_drone(self, index: int) -> None:
        """Take a drone out of the race: moved far outside the field and no longer simulated."""
        far = (1000.0 + 10.0 * index, 1000.0, 5.0)
        self.drones[index].reset(far, 0.0)
        pb.changeDynamics(self.drones[index].body_id, -1, mass=0.0, physicsClientId=self.client)
        self.states[index] = self.drones[index].read_state()
        self.active[index] = False

    def unpark_all(self) -> None:
        for i, d in enumerate(self.drones):
            if not self.active[i]:
                pb.changeDynamics(d.body_id, -1, mass=d.params.mass, physicsClientId=self.client)
                pb.changeDynamics(d.body_id, -1, localInertiaDiagonal=list(d.params.inertia), physicsClientId=self.client)
                self.active[i] = True

    def reset_wind(self, rng: np.random.Generator) -> None:
        wind = self.params.wind
        self._gust = rng.normal(0.0, wind.gust_sigma, self._gust.shape) if wind.enabled else np.zeros_like(self._gust)
        self._apply_wind()

    def _apply_wind(self) -> None:
        wind = self.params.wind
        for i, d in enumerate(self.drones):
            d.wind = tuple(float(v) for v in np.asarray(wind.steady) + self._gust[i]) if wind.enabled else (0.0, 0.0, 0.0)

    def _advance_gusts(self, rng: np.random.Generator, dt: float) -> None:
        wind = self.params.wind
        if not wind.enabled or wind.gust_sigma <= 0:
            return
        a = math.exp(-dt / wind.gust_time_constant)
        self._gust = a * self._gust + wind.gust_sigma * math.sqrt(1 - a * a) * rng.standard_normal(self._gust.shape)
        self._apply_wind()

    # ---- stepping -----------------------------------------------------------------------------
    def _agent_contact(self) -> int | None:
        agent = self.drones[0].body_id
        for contact in pb.getContactPoints(bodyA=agent, physicsClientId=self.client):
            label = self._label_of_body.get(contact[2], LABEL_BACKGROUND)
            if contact[2] == self.ground_id and not self.airborne:
                continue
            return label
        return None

    def _may_touch(self) -> tuple[bool, bool]:
        """Can the agent touch anything / the rival within one control period?

        Contact queries are skipped when it cannot touch anything, and a replayed rival that it cannot
        reach is placed once per period (for the LiDAR) instead of at every substep. Conservative: the
        agent's reach is its speed plus full-thrust acceleration over the period plus its body radius,
        and each obstacle's bounding sphere is tested (the rival's with its own reach).
        """
        dt = 1.0 / self.params.control_hz
        agent = self.states[0]
        p = self.drones[0].params
        pos = np.asarray(agent.pos)

        def reach(state) -> float:
            speed = math.sqrt(sum(v * v for v in state.vel))
            return speed * dt + 0.5 * p.thrust_to_weight * 9.81 * dt * dt + p.collision_radius + 0.05

        r = reach(agent)
        rival = any(
            self.active[i] and math.dist(agent.pos, self.states[i].pos) < r + reach(self.states[i])
            for i in range(1, len(self.drones))
        )
        if rival or (self.airborne and pos[2] - r < 0.0):
            return True, rival
        return float(np.min(np.linalg.norm(self._gate_centres - pos, axis=1))) < r + self._gate_radius, False

    def step(self, commands, rng: np.random.Generator | None = None, replay=None, record: list | None = None) -> StepResult:
        """Run one control period.

        ``commands[i] = (v_des_world (3,), yaw_rate)`` for each simulated drone. ``replay = (i, flight,
        first)`` moves drone ``i`` along a recorded ``RivalFlight`` from physics step ``first`` instead of
        simulating it. ``record`` (a list) receives the agent's ``DroneState`` after every substep.
        """
        k_sub = self.params.substeps
        n = len(self.drones)
        if rng is not None:
            self._advance_gusts(rng, 1.0 / self.params.control_hz)
        replayed = replay[0] if replay is not None and self.active[replay[0]] else -1
        simulated = [i for i in range(n) if self.active[i] and i != replayed]
        states = self.states
        paths = {i: [states[i].pos] for i in simulated}  # positions after each substep
        # bound methods looked up once: this loop runs at 240 Hz
        loops = [(i, self.controllers[i].compute, self.drones[i].apply_motor_commands, self.drones[i].read_state,
                  commands[i][0], commands[i][1]) for i in simulated]
        contact = None
        run = 0
        c = self.client
        step_simulation = pb.stepSimulation
        check_contacts, rival_near = self._may_touch()
        takeoff_z = self._spawn_z + self.params.takeoff_height
        for k in range(k_sub):
            for i, compute, apply, _, v_des, yaw_rate in loops:
                apply(compute(states[i], v_des, yaw_rate), states[i])
            if replayed >= 0 and rival_near:
                self._teleport(replayed, replay[1], replay[2] + k)
            step_simulation(physicsClientId=c)
            run = k + 1
            for i, _, _, read, _, _ in loops:
                states[i] = read()
                paths[i].append(states[i].pos)
            if record is not None:
                record.append(states[0])
            if not self.airborne and states[0].pos[2] > takeoff_z:
                self.airborne = True
            if check_contacts:
                contact = self._agent_contact()
                if contact is not None:
                    break
        if replayed >= 0:
            flight, first = replay[1], replay[2]
            if not rival_near:  # out of reach: placed once, where the LiDAR will see it
                self._teleport(replayed, flight, first + run)
            states[replayed] = self._recorded_state(flight, first + run)
            idx = np.minimum(np.arange(first, first + run + 1), flight.steps - 1)
            paths[replayed] = flight.positions[idx]
        for i in range(n):  # parked drones stand still
            if i not in paths:
                paths[i] = [states[i].pos] * (run + 1)
        agent = np.asarray(paths[0])
        rival = np.asarray(paths[1]) if n > 1 else None
        return StepResult(agent, rival, contact, run)

    def _teleport(self, i: int, flight, index: int) -> None:
        pos, quat, vel, omega = flight.pose(index)
        body, c = self.drones[i].body_id, self.client
        pb.resetBasePositionAndOrientation(body, pos, quat, physicsClientId=c)
        pb.resetBaseVelocity(body, vel, omega, physicsClientId=c)

    @staticmethod
    def _recorded_state(flight, index: int) -> DroneState:
        pos, quat, vel, omega = flight.pose(index)
        return DroneState(pos, quat, pb.getMatrixFromQuaternion(quat), vel, omega)

    def rival_hit_gate(self) -> bool:
        if len(self.drones) < 2 or not self.active[1]:
            return False
        gates = set(self.gate_ids)
        return any(
            ct[2] in gates for ct in pb.getContactPoints(bodyA=self.drones[1].body_id, physicsClientId=self.client)
        )

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None
