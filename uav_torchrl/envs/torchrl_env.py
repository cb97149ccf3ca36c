"""TorchRL side of the gate race: ``GymWrapper`` + the transforms that restore DESIGN.md's keys.

``make_torchrl_env(cfg)`` returns a ``TransformedEnv`` whose tensordicts carry ``("lidar", "points")``
(R, 3) float32, ``("lidar", "mask")`` (R,) bool, ``"state"`` (S,) float32, ``("race", ...)`` metrics read
from ``info`` (gates passed, lap time, crash, positions), ``("reward_terms", name)`` per term and, with
``truth=True``, ``("truth", "points")`` and ``("truth", "labels")`` for datasets. ``StepCounter`` and
``RewardSum`` come last. GymWrapper was chosen over a native ``EnvBase``: its overhead is small next to
the physics and LiDAR (``uav-bench`` measures both).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import (
    Compose,
    DTypeCastTransform,
    ParallelEnv,
    RenameTransform,
    RewardSum,
    StepCounter,
    TransformedEnv,
)
from torchrl.envs.gym_like import BaseInfoDictReader
from torchrl.envs.libs.gym import GymWrapper

from .gate_race import GateRaceEnv
from .reward import TERMS

ENV_SECTIONS = ("env", "track", "lidar", "rival", "reward")
RACE_KEYS = {  # info key -> (dtype, shape)
    "gates_passed": (torch.int64, ()),
    "next_gate": (torch.int64, ()),
    "lap_time_s": (torch.float32, ()),
    "crashed": (torch.bool, ()),
    "lost": (torch.bool, ()),
    "sim_time_s": (torch.float32, ()),
    "position": (torch.float32, (3,)),
    "rival_position": (torch.float32, (3,)),
    "rival_gates_passed": (torch.int64, ()),
    "rival_lap_time_s": (torch.float32, ()),
}

MISSING = {"lap_time_s": np.nan, "rival_lap_time_s": np.nan, "rival_position": np.nan}  # info keys that come and go


def plain(cfg: Any) -> Any:
    """A nested mapping (dict, OmegaConf DictConfig, ...) as plain dicts and lists, picklable."""
    if hasattr(cfg, "items"):
        return {str(k): plain(v) for k, v in cfg.items()}
    if isinstance(cfg, (list, tuple)) or (hasattr(cfg, "__iter__") and not isinstance(cfg, (str, bytes))):
        return [plain(v) for v in cfg]
    return cfg


def env_sections(cfg: Mapping) -> dict:
    """The parts of a run config that build ``GateRaceEnv`` (``env, track, lidar, rival, reward``)."""
    cfg = plain(cfg)
    return {k: cfg[k] for k in ENV_SECTIONS if k in cfg and cfg[k] is not None}


def make_gym_env(cfg: Mapping) -> GateRaceEnv:
    return GateRaceEnv(**env_sections(cfg))


class RaceInfoReader(BaseInfoDictReader):
    """Copies race metrics, reward terms and (optionally) the simulator's truth from ``info``."""

    def __init__(self, num_rays: int, truth: bool = False):
        self.truth = truth
        race = Composite({k: Unbounded(shape, dtype=dt) for k, (dt, shape) in RACE_KEYS.items()})
        terms = Composite({k: Unbounded((), dtype=torch.float32) for k in TERMS})
        spec = {"race": race, "reward_terms": terms}
        if truth:
            spec["truth"] = Composite(
                points=Unbounded((num_rays, 3), dtype=torch.float32),
                labels=Unbounded((num_rays,), dtype=torch.int64),  # -1 no hit, 0 background, 1 gate, 2 drone
            )
        self._spec = Composite(spec)

    def __call__(self, info: dict, tensordict: TensorDictBase) -> TensorDictBase:
        for key, (dtype, shape) in RACE_KEYS.items():
            value = info.get(key, MISSING.get(key, 0))
            tensordict.set(("race", key), torch.as_tensor(np.broadcast_to(value, shape), dtype=dtype))
        for name, value in info["reward_terms"].items():
            tensordict.set(("reward_terms", name), torch.tensor(value, dtype=torch.float32))
        if self.truth:
            tensordict.set(("truth", "points"), torch.from_numpy(info["truth_points"]))
            tensordict.set(("truth", "labels"), torch.from_numpy(info["truth_labels"]))
        return tensordict

    @property
    def info_spec(self) -> Composite:
        return self._spec


def make_torchrl_env(cfg: Mapping, *, truth: bool = False, device: str | torch.device = "cpu") -> TransformedEnv:
    """The gate race as a TorchRL ``TransformedEnv`` with DESIGN.md's keys (see the module docstring)."""
    gym_env = make_gym_env(cfg)
    base = GymWrapper(gym_env, device=device)
    base.set_info_dict_reader(RaceInfoReader(gym_env.lidar_params.num_rays, truth=truth))
    transforms = Compose(
        RenameTransform(in_keys=["observation"], out_keys=["state"]),
        DTypeCastTransform(torch.int8, torch.bool, in_keys=[("lidar", "mask")]),
        StepCounter(),
        RewardSum(),
    )
    return TransformedEnv(base, transforms)


class EnvFactory:
    """Picklable ``make_torchrl_env`` for worker processes (``import torchrl`` forces ``spawn``)."""

    def __init__(self, cfg: Mapping, truth: bool = False):
        self.cfg = env_sections(cfg)
        self.truth = truth

    def __call__(self) -> TransformedEnv:
        torch.set_num_threads(1)
        return make_torchrl_env(self.cfg, truth=self.truth)


def make_parallel_env(cfg: Mapping, num_workers: int, truth: bool = False) -> ParallelEnv:
    """``num_workers`` gate-race envs in worker processes (call under ``if __name__ == "__main__"``)."""
    if num_workers < 1:
        raise ValueError(f"num_workers must be >= 1, got {num_workers}")
    return ParallelEnv(num_workers, EnvFactory(cfg, truth), metadata_from_workers=True)


__all__ = ["make_torchrl_env", "make_gym_env", "make_parallel_env", "EnvFactory", "RaceInfoReader"]
