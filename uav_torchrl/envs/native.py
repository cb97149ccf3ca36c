"""``GateRaceTorchEnv``: the gate race as a native TorchRL ``EnvBase`` around ``GateRaceEnv``.

Out (per step, DESIGN.md's keys): ``("lidar", "points")`` (R, 3) float32, ``("lidar", "mask")`` (R,) bool,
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

from .gate_race import GateRaceEnv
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


def _td(data: dict) -> TensorDict:
    return TensorDict._new_unsafe(data, batch_size=_SCALAR)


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


def info_tensors(info: dict, truth: bool) -> dict:
    """``race``, ``reward_terms`` (and ``truth``) sub-tensordicts from a step's ``info``.

    One tensor per dtype, unbound into per-key views: a torch call costs microseconds here, and this runs
    at every env step.
    """
    race = {}
    for dtype, keys in RACE_SCALARS.items():
        values = np.array([info.get(k, MISSING.get(k, 0)) for k in keys], dtype=_NUMPY[dtype])
        race.update(zip(keys, torch.from_numpy(values).unbind()))
    vectors = np.array([info.get(k, MISSING.get(k)) for k in RACE_VECTORS], dtype=np.float32)
    race.update(zip(RACE_VECTORS, torch.from_numpy(vectors).unbind()))
    terms = info["reward_terms"]
    values = torch.tensor(list(terms.values()), dtype=torch.float32).unbind()
    out = {"race": _td(race), "reward_terms": _td(dict(zip(terms, values)))}
    if truth:
        out["truth"] = _td({"points": torch.from_numpy(info["truth_points"]), "labels": torch.from_numpy(info["truth_labels"])})
    return out


class GateRaceTorchEnv(EnvBase):
    """TorchRL env over one ``GateRaceEnv`` (see the module docstring for the keys)."""

    def __init__(self, env: GateRaceEnv, truth: bool = False, device: str | torch.device = "cpu"):
        super().__init__(device=device, batch_size=torch.Size([]))
        self.env = env  # a GateRaceEnv, or a Gymnasium wrapper around one (e.g. RecordEpisodes)
        self.truth = truth
        self._next_seed: int | None = None
        race = env.unwrapped
        n_rays, r_max = race.lidar_params.num_rays, race.lidar_params.range_max
        obs = {
            "lidar": Composite(
                points=Bounded(-r_max, r_max, (n_rays, 3), dtype=torch.float32),
                mask=Binary(n=n_rays, shape=(n_rays,), dtype=torch.bool),
            ),
            "state": Unbounded((race.state_dim,), dtype=torch.float32),
            **info_specs(n_rays, truth),
        }
        self.observation_spec = Composite(obs)
        self.action_spec = Bounded(-1.0, 1.0, (4,), dtype=torch.float32)
        self.reward_spec = Unbounded((1,), dtype=torch.float32)
        self.done_spec = Composite(
            done=Binary(1, (1,), dtype=torch.bool),
            terminated=Binary(1, (1,), dtype=torch.bool),
            truncated=Binary(1, (1,), dtype=torch.bool),
        )

    def _observation(self, obs: dict, info: dict) -> dict:
        lidar = obs["lidar"]
        out = {
            "lidar": _td({"points": torch.from_numpy(lidar["points"]), "mask": torch.from_numpy(lidar["mask"]).bool()}),
            "state": torch.from_numpy(obs["state"]),
        }
        out.update(info_tensors(info, self.truth))
        return out

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        obs, info = self.env.reset(seed=self._next_seed)
        self._next_seed = None
        out = self._observation(obs, info)
        false = torch.zeros(1, dtype=torch.bool)
        out.update(done=false, terminated=false.clone(), truncated=false.clone())
        return _td(out)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy()
        obs, reward, terminated, truncated, info = self.env.step(action)
        out = self._observation(obs, info)
        out["reward"] = torch.tensor([reward], dtype=torch.float32)
        out["terminated"] = torch.tensor([terminated])
        out["truncated"] = torch.tensor([truncated])
        out["done"] = torch.tensor([terminated or truncated])
        return _td(out)

    def _set_seed(self, seed: int | None) -> None:
        self._next_seed = seed

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.env.close()
        super().close(raise_if_closed=raise_if_closed)
