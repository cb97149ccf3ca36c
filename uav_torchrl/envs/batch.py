"""``GateRaceBatch``: N gate races in one PyBullet world, stepped together; ``GateRaceVecEnv``, its
Gymnasium vector env (``gymnasium.make_vec("uav_torchrl/GateRace-v0", num_envs=N)``).

Each env is a ``GateRaceEnv`` racing in its own cell of a shared ``RaceWorld`` (``sim/world.py``), with
everything it has alone: its seed and random generator, spawn, start and gate jitter, per-episode random
track, rival, wind, LiDAR noise and truth labels. A batch step runs every env's ``begin_step``, then one
control period of the world for all drones (one ``stepSimulation`` per physics substep), every env's
``settle_step``, one ``rayTestBatch`` for all LiDARs, their noise in one call (one random stream per
env), and every env's ``finish_step``.

Seeding: ``reset(seed=s)`` seeds env ``i`` with ``s + i``, so env ``i`` of a batch flies exactly as a
single ``GateRaceEnv`` reset with ``seed=s + i`` and given the same actions (to float rounding: tested
against golden trajectories recorded from the single env). Later resets without a seed continue each
env's own generator, as a single env's do.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..params import build
from ..sim.lidar import LidarParams
from ..sim.rival import RivalParams
from ..sim.world import RaceWorld
from .config import EnvParams, TrackSource
from .gate_race import GateRaceEnv
from .lidar_scan import LidarScan, scans_from_hits


class GateRaceBatch:
    """``num_envs`` gate races in one world (see the module docstring).

    In: ``num_envs`` and the ``GateRaceEnv`` arguments (``env, track, lidar, rival, reward, obstacles``), shared by all
    envs. ``reset(seed, envs)`` resets the envs ``envs`` (default: all) and returns their ``(obs, info)``
    pairs; ``step(actions)`` takes (num_envs, 4) actions and returns a list of per-env
    ``(obs, reward, terminated, truncated, info)``, as ``GateRaceEnv.step`` does. ``envs[i]`` is env ``i``'s
    ``GateRaceEnv`` (its ``track``, ``progress``, ``world.state(0)`` ... as for a single env).
    """

    def __init__(self, num_envs: int, env: Any = None, track: Any = "soccer_easy", lidar: Any = None,
                 rival: Any = None, reward: Any = None, obstacles: Any = None):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        params = build(EnvParams, env, "env")
        rival_params = build(RivalParams, rival, "rival")
        first_track = TrackSource(track, params.track_file).track(np.random.default_rng(0))
        lidar_params = build(LidarParams, lidar, "lidar")
        # how far a drone's rays reach from its cell's origin: the field (or the track, if it reaches
        # beyond), then env.max_distance from a gate, then the LiDAR's range (+ jitter and margin)
        extent = max(0.5 * max(params.world.field_size), float(np.abs(first_track.centres[:, :2]).max()))
        reach = extent + params.max_distance + lidar_params.range_max + params.gate_jitter.position_m + 10.0
        self.world = RaceWorld(params.world, params.drone, params.controller, lidar_params, first_track,
                               rival_params.enabled, num_envs=int(num_envs), spacing=2.0 * reach)
        self.envs = [GateRaceEnv(env, track, lidar, rival, reward, slot=self.world.slot(i), obstacles=obstacles)
                     for i in range(num_envs)]
        self.num_envs = int(num_envs)
        self._rngs = None

    def reset(self, seed: int | None = None, envs: Sequence[int] | None = None) -> list[tuple[dict, dict]]:
        envs = range(self.num_envs) if envs is None else envs
        return [self.envs[i].reset(seed=None if seed is None else int(seed) + int(i)) for i in envs]

    def step(self, actions, envs: Sequence[int] | None = None) -> list[tuple | None]:
        """Step the envs ``envs`` (default: all) with their rows of ``actions`` (num_envs, 4); the others
        stand still and get ``None``."""
        actions = np.asarray(actions, dtype=np.float32)
        if actions.shape != (self.num_envs, 4):
            raise ValueError(f"actions must have shape ({self.num_envs}, 4), got {actions.shape}")
        envs = list(range(self.num_envs)) if envs is None else [int(i) for i in envs]
        stepping = [self.envs[i] for i in envs]
        commands = np.empty((len(envs), self.world.drones_per_env, 4))
        replays = [None] * len(envs)
        for j, (i, env) in enumerate(zip(envs, stepping)):
            commands[j], replays[j] = env.begin_step(actions[i])
        results = self.world.step(commands, envs, rngs=[env.np_random for env in stepping], replays=replays)
        for env, result in zip(stepping, results):
            env.settle_step(result)
        scanning = [j for j, env in enumerate(stepping) if env.scan_due]  # a slower LiDAR holds its scan
        scans: list[LidarScan | None] = [None] * len(envs)
        if scanning:
            dist, labels, _ = self.world.cast([envs[j] for j in scanning])
            new = scans_from_hits(dist, labels, stepping[0].lidar_directions, [stepping[j].scan_noise for j in scanning])
            for row, j in enumerate(scanning):
                scans[j] = new[row]
        out: list[tuple | None] = [None] * self.num_envs
        for j, (i, env) in enumerate(zip(envs, stepping)):
            out[i] = env.finish_step(scans[j])
        return out

    def close(self) -> None:
        self.world.close()


def _stack(items: list) -> Any:
    """A list of per-env observations (nested dicts of arrays) as one dict of stacked arrays."""
    first = items[0]
    if isinstance(first, dict):
        return {k: _stack([item[k] for item in items]) for k in first}
    return np.stack(items)


class GateRaceVecEnv(VectorEnv):
    """Gymnasium vector env over a ``GateRaceBatch`` (``gymnasium.make_vec("uav_torchrl/GateRace-v0",
    num_envs=N, vectorization_mode="vector_entry_point", **GateRaceEnv kwargs)``).

    Observations are the single env's, stacked: ``lidar.points`` (N, R, 3), ``lidar.mask`` (N, R) int8,
    ``state`` (N, S); rewards, terminated, truncated (N,). ``infos``: Gymnasium's vector form (each key an
    array over envs with a ``_key`` mask) of the scalar and vector entries of the single env's info.
    Autoreset: ``AutoresetMode.NEXT_STEP`` (Gymnasium's default): the step after an env's terminated or
    truncated step resets it, ignores its action and returns its first observation with reward 0.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, **kwargs):
        self.batch = GateRaceBatch(num_envs, **kwargs)
        self.num_envs = self.batch.num_envs
        single = self.batch.envs[0]
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, bool)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._autoreset[:] = False
        out = self.batch.reset(seed=seed)
        return _stack([o for o, _ in out]), self._infos([i for _, i in out])

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float32)
        if actions.shape != (self.num_envs, 4):
            raise ValueError(f"actions must have shape ({self.num_envs}, 4), got {actions.shape}")
        done = np.flatnonzero(self._autoreset)
        # NEXT_STEP: the envs that ended last step reset now (their actions are ignored); the others step
        outs = self.batch.step(actions, np.flatnonzero(~self._autoreset))
        if done.size:
            for i, (obs, info) in zip(done.tolist(), self.batch.reset(envs=done.tolist())):
                outs[i] = (obs, 0.0, False, False, info)
        obs = _stack([o[0] for o in outs])
        rewards = np.array([o[1] for o in outs], dtype=np.float64)
        terminated = np.array([o[2] for o in outs], dtype=bool)
        truncated = np.array([o[3] for o in outs], dtype=bool)
        self._autoreset = terminated | truncated
        return obs, rewards, terminated, truncated, self._infos([o[4] for o in outs])

    def _infos(self, infos: list[dict]) -> dict:
        out: dict = {}
        for i, info in enumerate(infos):
            for key, value in info.items():
                if isinstance(value, dict):
                    continue
                out = self._add_info(out, {key: value}, i)
        return out

    def close_extras(self, **kwargs) -> None:
        self.batch.close()


def make_vec(num_envs: int = 1, **kwargs) -> GateRaceVecEnv:
    """The ``vector_entry_point`` of ``uav_torchrl/GateRace-v0``."""
    return GateRaceVecEnv(num_envs=num_envs, **kwargs)


__all__ = ["GateRaceBatch", "GateRaceVecEnv", "make_vec"]
