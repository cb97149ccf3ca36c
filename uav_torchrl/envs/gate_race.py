"""``GateRaceEnv``: race a quadrotor through the gates of a track from LiDAR and flight state.

Observation (``gymnasium.spaces.Dict``)
    ``lidar.points`` (R, 3) float32, body-frame returns with sensor noise (zeros where no return);
    ``lidar.mask`` (R,) MultiBinary, the ray returned; ``state`` (S,) float32, S = 13 + 6 * observed_gates:
    velocity (3, m/s), gravity direction (3), body rates (3, rad/s), last action (4), then for each of
    the next ``observed_gates`` gates its centre (3, m) and flight direction (3), in the body frame
    (``env.state_frame=heading``: in the heading frame, with the body z axis for the gravity direction).
Action
    Box(-1, 1, (4,)): velocity command (vx, vy, vz) in the heading frame (yaw only) times
    ``env.action.max_speed`` with the speed clipped to that norm, and yaw rate times ``max_yaw_rate``.
    Out-of-range values are clipped; NaN or infinite values raise ``ValueError``.
Reward (``conf/reward/``, each term in ``info["reward_terms"]``, episode sums in ``info["reward_sums"]``)
    progress (decrease of the L2 distance to the next gate centre), gate_pass, gate_potential (near the
    frame), crash, lost, time, smoothness.
Termination
    crash (contact with a gate, the rival, an obstacle, or the ground after take-off), lost (farther than
    ``env.max_distance`` from the next gate), ``env.laps`` laps complete. Truncation: ``env.time_limit_s``
    of sim time (300 s, the paper's timer) or ``env.max_steps``.
Info (every step)
    ``truth_points`` (R, 3), ``truth_labels`` (R,) (0 background, 1 gate, 2 drone, 3 obstacle, -1 no hit),
    ``scan_fresh`` (the LiDAR scanned at this step; with ``lidar.rate_hz`` below the control rate the
    observation holds the last scan, in the body frame of the pose it was cast from, between scans),
    ``gates_passed``, ``next_gate``, ``crashed``, ``crash_cause`` ("", "gate", "ground", "drone", "obstacle"), ``lost``,
    ``completed`` (all ``env.laps`` laps flown without crash or loss),
    ``sim_time_s``, ``position`` (world), the reward terms; ``lap_time_s`` only at the step a lap completes;
    with a rival ``rival_position``, ``rival_gates_passed`` and, once it has a lap, ``rival_lap_time_s``.

Config (``conf/env/race.yaml`` unless noted; defaults)
    ======================================  =======================================================
    ``env.world.physics_hz / control_hz``   240 / 20 Hz
    ``env.action.max_speed / max_yaw_rate`` 15 m/s / 3 rad/s
    ``env.laps``, ``env.max_distance``      1 lap, 30 m
    ``env.time_limit_s``, ``env.max_steps`` 300 s, null (= time limit x control rate)
    ``env.spawn``                           ``start`` | ``random_segment`` | ``mixed`` (1/2 each)
    ``env.start_jitter``, ``gate_jitter``   ``{position_m, yaw_deg}``, both 0
    ``env.gate_scales``                     [1.0]: one drawn per episode scales every gate's opening
    ``env.observed_gates``                  2
    ``env.state_frame``                     ``body`` | ``heading`` (the action's frame)
    ``env.track_file`` / ``track=``         a YAML path / ``soccer_easy``, ``soccer_medium``, ``random``
    ``lidar.*`` (``conf/lidar/``)           16 x 48 rays, 90 deg, 0.3-40 m, noise on, a scan per step
    ``rival.*`` (``conf/rival/``)           spline baseline at 10 m/s, 5 m/s^2; ``rival=none``
    ``reward.*`` (``conf/reward/``)         term weights
    ``obstacles.*`` (``conf/obstacles/``)   ``none`` | ``static`` | ``dynamic``: bodies on the legs of the lap,
                                            drawn per episode, seen only by the LiDAR (``sim/obstacles.py``)
    ======================================  =======================================================
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..params import build
from ..sim.lidar import LABEL_BACKGROUND, LABEL_DRONE, LABEL_GATE, LABEL_OBSTACLE, LidarParams, ray_directions
from ..sim.obstacles import Obstacle, ObstacleParams, draw_layout
from ..sim.quadrotor import DroneState
from ..sim.race import RaceProgress
from ..sim.rival import RivalParams
from ..sim.rival_flight import Rival
from ..sim.track import Track, jitter_track, scale_gates
from ..sim.world import RaceWorld
from ..sim.world_params import StepResult
from ..sim.world_slot import WorldSlot
from .config import EnvParams, TrackSource
from .lidar_scan import LidarScan, ScanNoise, scans_from_hits
from .observation import state_vector
from .reward import TERMS, RewardParams, frame_proximity, reward_terms

CRASH_CAUSES = {LABEL_GATE: "gate", LABEL_DRONE: "drone", LABEL_BACKGROUND: "ground", LABEL_OBSTACLE: "obstacle"}


class GateRaceEnv(gym.Env):
    """Gymnasium env of the gate race (see the module docstring for spaces, reward and termination).

    Arguments are dataclasses or plain mappings of them: ``env`` (``EnvParams``), ``track`` (a name under
    ``conf/track/``, a YAML path, a mapping or a ``Track``), ``lidar`` (``LidarParams``), ``rival``
    (``RivalParams``) and ``reward`` (``RewardParams``). ``slot``: an env of a shared ``RaceWorld`` to race
    in (``GateRaceBatch`` makes them); by default the env builds a world of its own.

    A step is ``begin_step`` (the drones' commands from the action), the world's control period,
    ``settle_step`` (race bookkeeping, reward) and ``finish_step`` (the LiDAR scan and the observation):
    ``GateRaceBatch`` runs the world's period and the ray casts once for all its envs.
    """

    metadata = {"render_modes": []}

    def __init__(self, env: Any = None, track: Any = "soccer_easy", lidar: Any = None, rival: Any = None, reward: Any = None,
                 slot: WorldSlot | None = None, obstacles: Any = None):
        self.params = build(EnvParams, env, "env")
        self.lidar_params = build(LidarParams, lidar, "lidar")
        self.rival_params = build(RivalParams, rival, "rival")
        self.reward_params = build(RewardParams, reward, "reward")
        self.obstacle_params = build(ObstacleParams, obstacles, "obstacles")
        self.tracks = TrackSource(track, self.params.track_file)
        self.base_track = self.tracks.track(np.random.default_rng(0))
        p = self.params
        fixed = (self.tracks.fixed is not None and p.gate_jitter.position_m == 0 and p.gate_jitter.yaw_deg == 0
                 and not p.world.wind.enabled and not self.obstacle_params.enabled)  # then the rival's flight is the same in every episode
        self.rival = Rival(self.rival_params, p.world, p.drone, p.controller, fixed) if self.rival_params.enabled else None
        if slot is None:
            self.world = RaceWorld(p.world, p.drone, p.controller, self.lidar_params, self.base_track,
                                   self.rival_params.enabled).slot(0)
            self._owns_world = True
        else:
            self.world = slot
            self._owns_world = False
            slot.set_track(self.base_track)
        self.lidar_directions = ray_directions(self.lidar_params).astype(np.float32)  # (R, 3) body frame
        self.scan_noise = ScanNoise(self.lidar_params)  # this env's LiDAR noise stream
        self.steps_per_scan = self.lidar_params.steps_per_scan(p.world.control_hz)
        self._scan = None  # the latest LiDAR scan, held between scans of a LiDAR slower than the control rate
        self._lidar_clock = 0  # control steps since the env was made: the LiDAR keeps its phase across resets
        self.control_dt = 1.0 / p.world.control_hz
        self.physics_dt = self.world.physics_dt
        n_rays = self.lidar_params.num_rays
        r = self.lidar_params.range_max
        self.state_dim = 13 + 6 * p.observed_gates
        self.observation_space = spaces.Dict(
            {
                "lidar": spaces.Dict(
                    {
                        "points": spaces.Box(-r, r, (n_rays, 3), np.float32),
                        "mask": spaces.MultiBinary(n_rays),
                    }
                ),
                "state": spaces.Box(-np.inf, np.inf, (self.state_dim,), np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.track: Track = self.base_track
        self.progress: RaceProgress | None = None

    # ---- reset ----------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        rng = self.np_random
        p = self.params
        track = self.tracks.track(rng)
        track = jitter_track(track, rng, p.gate_jitter.position_m, p.gate_jitter.yaw_deg)
        scales = p.gate_scales  # one value draws nothing: the random streams stay those of the nominal track
        track = scale_gates(track, scales[0] if len(scales) == 1 else scales[int(rng.integers(len(scales)))])
        if track != self.track or not self.world.gate_ids:
            self.world.set_track(track)
        self.track = track
        self.world.unpark_all()
        self.world.reset_wind(rng)
        pos, yaw, next_gate, airborne = self._spawn(track, rng)
        if self.obstacle_params.enabled or self.world.obstacles:  # kind none draws nothing: the streams stay
            self.world.set_obstacles(draw_layout(track, self.obstacle_params, rng, keep_clear=(pos, track.start[:3])))
        self.world.reset_drone(0, pos, yaw, spinning=airborne)
        self.progress = RaceProgress(track, p.laps, self.physics_dt)
        self.progress.reset(next_gate)
        if self.rival is not None:
            start, yaw = self.rival.reset(track, self.world.obstacles)
            self.world.reset_drone(1, start, yaw, spinning=start[2] > 0.3)
        self.t = 0.0
        self.steps = 0
        self._scan = None  # the reset observation always holds a new scan
        self.last_action = np.zeros(4, np.float32)
        self.reward_sums = dict.fromkeys(TERMS, 0.0)
        self.crash_cause = ""
        self._distance = self._gate_distance()
        self.scan_noise.reseed(rng)
        return self._observe(self._info_base())

    def _spawn(self, track: Track, rng: np.random.Generator) -> tuple[np.ndarray, float, int, bool]:
        p = self.params
        j = p.start_jitter
        dx, dy = rng.uniform(-j.position_m, j.position_m, 2) if j.position_m > 0 else (0.0, 0.0)
        dyaw = math.radians(rng.uniform(-j.yaw_deg, j.yaw_deg)) if j.yaw_deg > 0 else 0.0
        spawn = p.spawn
        if spawn == "mixed":  # half the episodes from the start (take-off), half mid-track
            spawn = "start" if rng.random() < 0.5 else "random_segment"
        if spawn == "start":
            x, y, z, yaw_deg = track.start
            return np.array([x + dx, y + dy, z]), math.radians(yaw_deg) + dyaw, 0, z > 0.3
        gates = track.gates
        k = int(rng.integers(len(gates)))
        a, b = gates[k - 1].centre, gates[k].centre
        frac = rng.uniform(0.1, 0.7)
        pos = a + frac * (b - a) + np.array([dx, dy, 0.0])
        heading = b - pos
        return pos, math.atan2(heading[1], heading[0]) + dyaw, k, True

    # ---- step -----------------------------------------------------------------------------------
    def command_from_action(self, action: np.ndarray) -> tuple[tuple[float, float, float], float]:
        """World-frame velocity setpoint and yaw rate for a normalised action (clipped to [-1, 1])."""
        a = self.params.action
        vx, vy, vz = (float(v) * a.max_speed for v in action[:3])
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if speed > a.max_speed:
            k = a.max_speed / speed
            vx, vy, vz = vx * k, vy * k, vz * k
        yaw = self.world.state(0).yaw
        c, s = math.cos(yaw), math.sin(yaw)
        return (c * vx - s * vy, s * vx + c * vy, vz), float(action[3]) * a.max_yaw_rate

    def step(self, action):
        commands, replay = self.begin_step(action)
        self.settle_step(self.world.step(commands, self.np_random, replay=replay))
        return self.finish_step()

    def begin_step(self, action) -> tuple[np.ndarray, tuple | None]:
        """Check the action; return the drones' commands (drones, 4) (world velocity setpoint, yaw rate) and
        the rival's replay ``(flight, first physics step)`` or ``None``."""
        if self.progress is None:
            raise RuntimeError("GateRaceEnv.step() called before reset()")
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (4,):
            raise ValueError(f"action must have shape (4,), got {action.shape}")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite, got {action.tolist()}")
        self._action = np.clip(action, -1.0, 1.0)
        world = self.world
        velocity, yaw_rate = self.command_from_action(self._action)
        commands = np.zeros((world.num_drones, 4))
        commands[0] = (*velocity, yaw_rate)
        self._rival_active = self.rival is not None and world.active[1]
        replay = None
        if self._rival_active:
            commands[1], replay = self.rival.command(world.state(1), self.t)
        return commands, replay

    def settle_step(self, result: StepResult) -> None:
        """The race's bookkeeping after the world ran the control period of ``begin_step``: gates, laps,
        the rival (parked once its flight is over), reward terms, termination. ``finish_step`` then observes."""
        action, world = self._action, self.world
        t0 = self.t
        self.t += result.substeps_run * self.physics_dt
        self.steps += 1
        self._lidar_clock += 1

        laps_before = self.progress.laps_done
        gate_before = self.progress.next_gate
        passed = self.progress.update(result.agent_positions, t0)
        if self._rival_active and self.rival.advance(result, t0, self.t, world.rival_hit_gate):
            world.park_drone(1)

        pos = np.asarray(world.state(0).pos)
        crashed = result.contact is not None
        if passed:  # progress towards the gate targeted at the start of the step
            g = self.track.gates[gate_before]
            progress_m = self._distance - math.dist(pos, (g.x, g.y, g.z))
        else:
            progress_m = self._distance - self._gate_distance()
        self._distance = self._gate_distance()
        lost = not crashed and self._distance > self.params.max_distance
        proximity = frame_proximity(
            pos,
            self.track.gates[self.progress.next_gate],
            self.params.world.gate_bar_width,
            self.reward_params.potential_margin,
            self.reward_params.potential_depth,
        )
        terms = reward_terms(
            self.reward_params, progress_m, passed, proximity, crashed, lost, self.control_dt, action - self.last_action
        )
        for name, value in terms.items():
            self.reward_sums[name] += value
        self.last_action = action
        terminated = crashed or lost or self.progress.finished
        truncated = not terminated and (self.steps >= self.params.step_limit or self.t >= self.params.time_limit_s)

        info = self._info_base()
        info["reward_terms"] = terms
        info["crashed"] = crashed
        self.crash_cause = CRASH_CAUSES.get(result.contact, "") if crashed else ""
        info["crash_cause"] = self.crash_cause
        info["lost"] = lost
        info["completed"] = self.progress.finished and not crashed and not lost
        if self.progress.laps_done > laps_before:
            info["lap_time_s"] = self.progress.lap_times[-1]
        self._pending = (float(sum(terms.values())), terminated, truncated, info)

    @property
    def scan_due(self) -> bool:
        """Whether the LiDAR scans at the current step: every ``steps_per_scan``-th control step since the env
        was made, across episodes (a reset scans at once too). The envs of a batch step together, so they
        scan at the same steps and the point-cloud chain runs on the whole batch at once."""
        return self._lidar_clock % self.steps_per_scan == 0

    def finish_step(self, scan: LidarScan | None = None):
        """The Gymnasium step's outputs ``(obs, reward, terminated, truncated, info)`` of the settled step.

        ``scan``: this env's new LiDAR scan when the caller cast and noised it in one batch with other envs'
        (``scans_from_hits``, for the envs whose ``scan_due``); cast here otherwise."""
        reward, terminated, truncated, info = self._pending
        obs, info = self._observe(info, scan)
        return obs, reward, terminated, truncated, info

    # ---- what outside code reads (evaluation, the teacher, the recorder, the dataset tool) ----------------
    def agent_state(self) -> DroneState:
        """The agent drone's state in this race's frame (position, quaternion, rotation, velocities)."""
        return self.world.state(0)

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """This episode's obstacles (``sim/obstacles.py``; never in the observation but through the LiDAR)."""
        return self.world.obstacles

    def obstacle_positions(self) -> np.ndarray:
        """(M, 3) where the obstacles are now, in this race's frame."""
        return self.world.obstacle_positions()

    def rival_state(self) -> DroneState | None:
        """The rival's state (``None`` without a rival)."""
        return self.world.state(1) if self.rival is not None else None

    # ---- observation ----------------------------------------------------------------------------
    def _gate_distance(self) -> float:
        g = self.track.gates[self.progress.next_gate]
        return math.dist(self.world.state(0).pos, (g.x, g.y, g.z))

    def upcoming_gates(self) -> list:
        n = len(self.track.gates)
        return [self.track.gates[(self.progress.next_gate + k) % n] for k in range(self.params.observed_gates)]

    def _observe(self, info: dict, scan: LidarScan | None = None):
        s = self.world.state(0)
        fresh = self.scan_due or self._scan is None
        if fresh:
            if scan is None:
                dist, labels = self.world.cast()[:2]
                scan = scans_from_hits(dist[None], labels[None], self.lidar_directions, [self.scan_noise])[0]
            self._scan = scan
        scan = self._scan
        state = state_vector(s, self.last_action, self.upcoming_gates(), self.params.state_frame)
        obs = {"lidar": {"points": scan.points, "mask": scan.mask.astype(np.int8)}, "state": state}
        info["truth_points"] = scan.truth_points
        info["truth_labels"] = scan.truth_labels
        info["scan_fresh"] = fresh
        return obs, info

    def _info_base(self) -> dict:
        world = self.world
        info = {
            "gates_passed": self.progress.gates_passed,
            "next_gate": self.progress.next_gate,
            "crashed": False,
            "crash_cause": "",
            "lost": False,
            "completed": False,
            "sim_time_s": self.t,
            "position": np.asarray(world.state(0).pos, dtype=np.float64),
            "reward_terms": dict.fromkeys(TERMS, 0.0),
            "reward_sums": dict(self.reward_sums),
        }
        if self.rival is not None:
            progress = self.rival.progress
            info["rival_position"] = np.asarray(world.state(1).pos, dtype=np.float64)
            info["rival_gates_passed"] = progress.gates_passed
            if progress.lap_times:
                info["rival_lap_time_s"] = progress.lap_times[0]
        return info

    def rival_reference_lap(self) -> float:
        """The rival's first lap on this episode's track, flown alone from its start (NaN without a rival,
        or if it hits a gate). The episode ends at the agent's lap, often before the rival has one; this is
        its lap "in the same episode" (same jittered gates, same start) for the comparison."""
        return math.nan if self.rival is None else self.rival.reference_lap(self.track)

    def close(self) -> None:
        if self._owns_world:
            self.world.world.close()
