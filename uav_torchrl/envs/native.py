"""``GateRaceTorchEnv``: the gate race as a native TorchRL ``EnvBase`` around ``GateRaceEnv``.

Out (per step, the keys of docs/interfaces.md): ``("lidar", "points")`` (R, 3) float32, ``("lidar", "mask")`` (R,) bool,
``("lidar", "fresh")`` () bool (the LiDAR scanned at this step, else the points are the last scan's),
``"state"`` (S,) float32, ``("race", k)`` metrics read from ``info`` (``RACE_KEYS``), ``("reward_terms",
name)`` float32 per reward term, with ``truth=True`` also ``("truth", "points")`` (R, 3) and
``("truth", "labels")`` (R,) int64; ``reward`` (1,), ``done``/``terminated``/``truncated`` (1,) bool.
In: ``action`` (4,) float32 in [-1, 1].

It exists because ``GymWrapper`` costs ~1 ms a step here on top of the env (spec encoding, key renames,
dtype casts, an info reader): ``uav-bench`` measures both. Tensors are built once per step with
``TensorDict._new_unsafe``; the LiDAR arrays are wrapped without copying.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Composite, Unbounded
from torchrl.envs import EnvBase

from .reward import TERMS

RACE_SCALARS = {  # dtype -> info keys read as scalars
    torch.int64: ("gates_passed", "next_gate", "rival_gates_passed"),
    torch.float32: ("lap_time_s", "sim_time_s", "rival_lap_time_s"),
    torch.bool: ("crashed", "lost", "completed"),
}
RACE_VECTORS = ("position", "rival_position")  # float32 (3,), world frame
RACE_KEYS = {k: (dt, ()) for dt, keys in RACE_SCALARS.items() for k in keys} | {k: (torch.float32, (3,)) for k in RACE_VECTORS}
MISSING = {"lap_time_s": np.nan, "rival_lap_time_s": np.nan, "rival_position": (np.nan,) * 3}  # info keys that come and go
_NUMPY = {torch.float32: np.float32, torch.int64: np.int64, torch.bool: np.bool_}
_SCALAR = torch.Size([])


def info_specs(num_rays: int, truth: bool) -> dict:
    """Specs of what ``info_tensors`` returns."""
    specs = {
        "race": Composite({k: Unbounded(shape, dtype=dt) for k, (dt, shape) in RACE_KEYS.items()}),
        "reward_terms": Composite({k: Unbounded((), dtype=torch.float32) for k in TERMS}),
    }
    if truth:
        specs["truth"] = Composite(
            points=Unbounded((num_rays, 3), dtype=torch.float32),
            labels=Unbounded((num_rays,), dtype=torch.int64),  # -1 no hit, 0 background, 1 gate, 2 drone
        )
    return specs


def info_arrays(infos: list[dict], truth: bool) -> dict:
    """``race``, ``reward_terms`` (and ``truth``) as nested dicts of numpy arrays with a leading env dim,
    from each env's step ``info``: one array per dtype, split into per-key columns afterwards (this runs at
    every env step, and a numpy or torch call costs microseconds here)."""
    race = {}
    for dtype, keys in RACE_SCALARS.items():
        values = np.array([[info.get(k, MISSING.get(k, 0)) for k in keys] for info in infos], dtype=_NUMPY[dtype])
        race.update(zip(keys, values.T))
    vectors = np.array([[info.get(k, MISSING.get(k)) for k in RACE_VECTORS] for info in infos], dtype=np.float32)
    race.update(zip(RACE_VECTORS, vectors.transpose(1, 0, 2)))
    names = list(infos[0]["reward_terms"])
    terms = np.array([list(info["reward_terms"].values()) for info in infos], dtype=np.float32)
    out = {"race": race, "reward_terms": dict(zip(names, terms.T))}
    if truth:
        out["truth"] = {"points": np.stack([info["truth_points"] for info in infos]),
                        "labels": np.stack([info["truth_labels"] for info in infos])}
    return out


def _tensors(arrays: dict, batch_size: torch.Size, row: int | None) -> TensorDict:
    """Nested dicts of numpy arrays (leading env dim) as a TensorDict; ``row``: keep that env only (the
    unbatched env)."""
    out = {}
    for key, value in arrays.items():
        if isinstance(value, dict):
            out[key] = _tensors(value, batch_size, row)
        else:
            out[key] = torch.as_tensor(value if row is None else value[row])
    return TensorDict._new_unsafe(out, batch_size=batch_size)


def info_tensors(info: dict, truth: bool) -> dict:
    """``race``, ``reward_terms`` (and ``truth``) sub-tensordicts of one env's step ``info`` (for ``GymWrapper``)."""
    return dict(_tensors(info_arrays([info], truth), _SCALAR, 0).items())


class GateRaceTorchEnv(EnvBase):
    """TorchRL env over one ``GateRaceEnv`` (batch size ``()``) or a ``GateRaceBatch`` of N (batch size
    ``(N,)``); see the module docstring for the keys.

    Batched: ``set_seed(s)`` seeds env ``i`` with ``s + i`` at the next reset; a reset with a ``"_reset"``
    mask (N, 1) resets only those envs (each as a single env's reset), the others keep flying.
    Autoreset contract (TorchRL's): the ``("next", ...)`` entries of a done step hold the final observation
    of the episode (a truncated episode bootstraps from it); the collector or ``step_and_maybe_reset`` then
    resets the done envs and the reset observation goes to the root of the next step.
    """

    def __init__(self, env, truth: bool = False, device: str | torch.device = "cpu"):
        from .batch import GateRaceBatch

        self.batched = isinstance(env, GateRaceBatch)
        n = env.num_envs if self.batched else 1
        super().__init__(device=device, batch_size=torch.Size([n]) if self.batched else _SCALAR)
        self.env = env  # a GateRaceEnv (or a Gymnasium wrapper around one, e.g. RecordEpisodes), or a GateRaceBatch
        self.num_envs = n
        self.truth = truth
        self._next_seed: int | None = None
        self._last: dict | None = None  # the latest observation arrays of every env (batched: for partial resets)
        race = env.envs[0] if self.batched else env.unwrapped
        n_rays, r_max = race.lidar_params.num_rays, race.lidar_params.range_max
        obs = {
            "lidar": Composite(
                points=Bounded(-r_max, r_max, (n_rays, 3), dtype=torch.float32),
                mask=Binary(n=n_rays, shape=(n_rays,), dtype=torch.bool),
                fresh=Unbounded((), dtype=torch.bool),
            ),
            "state": Unbounded((race.state_dim,), dtype=torch.float32),
            **info_specs(n_rays, truth),
        }
        shape = self.batch_size
        self.observation_spec = Composite(obs).expand(shape) if self.batched else Composite(obs)
        self.action_spec = Bounded(-1.0, 1.0, (*shape, 4), dtype=torch.float32)
        self.reward_spec = Unbounded((*shape, 1), dtype=torch.float32)
        self.done_spec = Composite(
            done=Binary(1, (*shape, 1), dtype=torch.bool),
            terminated=Binary(1, (*shape, 1), dtype=torch.bool),
            truncated=Binary(1, (*shape, 1), dtype=torch.bool),
            shape=shape,
        )

    @property
    def races(self) -> list:
        """The ``GateRaceEnv`` of each env (their ``track``, ``progress``, ``agent_state()`` ...)."""
        return list(self.env.envs) if self.batched else [self.env.unwrapped]

    @property
    def world(self):
        """The ``RaceWorld`` all the envs race in."""
        return self.races[0].world.world

    def _arrays(self, observations: list[dict], infos: list[dict]) -> dict:
        arrays = {
            "lidar": {"points": np.stack([o["lidar"]["points"] for o in observations]),
                      "mask": np.stack([o["lidar"]["mask"] for o in observations]).astype(bool),
                      "fresh": np.array([info["scan_fresh"] for info in infos])},
            "state": np.stack([o["state"] for o in observations]),
        }
        arrays.update(info_arrays(infos, self.truth))
        return arrays

    def _td(self, arrays: dict) -> TensorDict:
        return _tensors(arrays, self.batch_size, None if self.batched else 0)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        seed, self._next_seed = self._next_seed, None
        if not self.batched:
            obs, info = self.env.reset(seed=seed)
            arrays = self._arrays([obs], [info])
        else:
            mask = tensordict.get("_reset", None) if tensordict is not None else None
            envs = list(range(self.num_envs)) if mask is None or self._last is None else \
                torch.nonzero(mask.reshape(self.num_envs, -1).any(-1)).flatten().tolist()
            outs = self.env.reset(seed=seed, envs=envs)
            fresh = self._arrays([o for o, _ in outs], [i for _, i in outs])
            arrays = fresh if self._last is None or len(envs) == self.num_envs else _put_rows(self._last, fresh, envs)
            self._last = arrays
        out = self._td(arrays)
        false = torch.zeros((*self.batch_size, 1), dtype=torch.bool)
        out.update(done=false, terminated=false.clone(), truncated=false.clone())
        return out

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy()
        if self.batched:
            outs = self.env.step(action)
        else:
            outs = [self.env.step(action)]
        arrays = self._arrays([o[0] for o in outs], [o[4] for o in outs])
        if self.batched:
            self._last = arrays
        out = self._td(arrays)
        shape = (*self.batch_size, 1)
        terminated = torch.tensor([o[2] for o in outs]).reshape(shape)
        truncated = torch.tensor([o[3] for o in outs]).reshape(shape)
        out["reward"] = torch.tensor([o[1] for o in outs], dtype=torch.float32).reshape(shape)
        out["terminated"], out["truncated"], out["done"] = terminated, truncated, terminated | truncated
        return out

    def _set_seed(self, seed: int | None) -> None:
        self._next_seed = seed

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.env.close()
        super().close(raise_if_closed=raise_if_closed)


def _put_rows(base: dict, rows: dict, envs: list[int]) -> dict:
    """``base`` (nested arrays, leading env dim) with rows ``envs`` replaced by ``rows``' (a copy)."""
    out = {}
    for key, value in base.items():
        if isinstance(value, dict):
            out[key] = _put_rows(value, rows[key], envs)
        else:
            value = value.copy()
            value[envs] = rows[key]
            out[key] = value
    return out
