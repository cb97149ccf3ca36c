"""TorchRL factory of the gate race: ``make_torchrl_env(cfg)`` and ``ParallelEnv`` workers.

The default backend is the native ``GateRaceTorchEnv`` (``envs/native.py``); ``backend="gym"`` wraps the
same Gymnasium env with ``GymWrapper`` plus the transforms that restore the keys of docs/interfaces.md (the wrapper
renames ``state`` to ``observation`` and delivers the mask as int8). ``uav-bench`` times both; the native
one is faster. Either way ``StepCounter`` and ``RewardSum`` come last.
"""

from __future__ import annotations

from typing import Any, Mapping

import torch
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import Compose, DTypeCastTransform, ParallelEnv, RenameTransform, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.gym_like import BaseInfoDictReader
from torchrl.envs.libs.gym import GymWrapper

from ..workers import die_with_parent
from .gate_race import GateRaceEnv
from .native import GateRaceTorchEnv, info_specs, info_tensors

ENV_SECTIONS = ("env", "track", "lidar", "rival", "reward", "obstacles")
BACKENDS = ("native", "gym")


def plain(cfg: Any) -> Any:
    """A nested mapping (dict, OmegaConf DictConfig, ...) as plain dicts and lists, picklable."""
    if hasattr(cfg, "items"):
        return {str(k): plain(v) for k, v in cfg.items()}
    if isinstance(cfg, (list, tuple)) or (hasattr(cfg, "__iter__") and not isinstance(cfg, (str, bytes))):
        return [plain(v) for v in cfg]
    return cfg


def env_sections(cfg: Mapping) -> dict:
    """The parts of a run config that build ``GateRaceEnv`` (``env, track, lidar, rival, reward, obstacles``; a
    config saved before obstacles existed has none)."""
    cfg = plain(cfg)
    return {k: cfg[k] for k in ENV_SECTIONS if k in cfg and cfg[k] is not None}


def make_gym_env(cfg: Mapping) -> GateRaceEnv:
    return GateRaceEnv(**env_sections(cfg))


class RaceInfoReader(BaseInfoDictReader):
    """For ``GymWrapper``: copies race metrics, reward terms (and the simulator's truth) from ``info``."""

    def __init__(self, num_rays: int, truth: bool = False):
        self.truth = truth
        self._spec = Composite(info_specs(num_rays, truth))

    def __call__(self, info: dict, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.update(info_tensors(info, self.truth))
        return tensordict

    @property
    def info_spec(self) -> Composite:
        return self._spec


def make_torchrl_env(
    cfg: Mapping, *, truth: bool = False, device: str | torch.device = "cpu", backend: str = "native", wrap=None,
    num_envs: int | None = None,
) -> TransformedEnv:
    """The gate race as a TorchRL ``TransformedEnv`` with the keys of docs/interfaces.md (see ``envs/native.py``).

    ``num_envs``: ``None`` (default) for one env of batch size ``()``; N for a ``GateRaceBatch`` of N races in
    one PyBullet world, batch size ``(N,)`` (the native backend only). ``wrap``: an optional callable applied
    to the Gymnasium env first (e.g. a recording wrapper; unbatched envs only).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if num_envs is not None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be None or an integer >= 1, got {num_envs!r}")
        if backend != "native" or wrap is not None:
            raise ValueError(f"num_envs={num_envs} needs backend='native' and no wrap= (got backend={backend!r}, "
                             f"wrap={wrap!r}): a batch steps all its envs in one world, a Gymnasium wrapper wraps one")
        from .batch import GateRaceBatch

        batch = GateRaceBatch(num_envs, **env_sections(cfg))
        return TransformedEnv(GateRaceTorchEnv(batch, truth=truth, device=device), Compose(StepCounter(), RewardSum()))
    gym_env = make_gym_env(cfg)
    if wrap is not None:
        gym_env = wrap(gym_env)
    if backend == "native":
        return TransformedEnv(GateRaceTorchEnv(gym_env, truth=truth, device=device), Compose(StepCounter(), RewardSum()))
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
    """Picklable ``make_torchrl_env`` for worker processes (``import torchrl`` forces ``spawn``).

    ``pipeline``: point-cloud transforms appended after the env (``envs/pipeline.py``), e.g. the
    denoise -> segment -> PointNet-features chain of ``conf/transforms/``, in one ``NewScansOnly``; a pipeline
    that reads ``("truth", ...)`` keys (``conf/transforms/obstacles_truth.yaml``) switches ``truth`` on. ``num_envs``:
    as in ``make_torchrl_env`` (a batch of N races per process).
    """

    def __init__(self, cfg: Mapping, truth: bool = False, backend: str = "native", pipeline: list | None = None,
                 record: tuple[str, int] | None = None, num_envs: int | None = None):
        if num_envs is not None and record is not None:
            raise ValueError(f"recording (record={record}) records one unbatched env; got num_envs={num_envs}")
        if backend not in BACKENDS:  # here, not only in the worker that calls it
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.num_envs = num_envs
        self.cfg = env_sections(cfg)
        self.pipeline = plain(pipeline) if pipeline else []
        if self.pipeline:
            from .pipeline import reads_truth

            truth = truth or reads_truth(self.pipeline)
        self.truth = truth
        self.backend = backend
        self.record = record  # (folder, every K-th episode) for MCAP recordings, or None

    def _wrap(self, env):
        from ..recording.record_wrapper import RecordEpisodes

        folder, every = self.record
        return RecordEpisodes(env, folder, every, metadata={"config": self.cfg})

    def __call__(self) -> TransformedEnv:
        torch.set_num_threads(1)
        die_with_parent()  # in a collector worker: a kill -9 of the run takes this process with it
        env = make_torchrl_env(self.cfg, truth=self.truth, backend=self.backend, wrap=self._wrap if self.record else None,
                               num_envs=self.num_envs)
        if self.pipeline:
            from transforms import NewScansOnly

            from .pipeline import build_pipeline, split_memory

            # one chain pass per new scan: a held scan (lidar.rate_hz below the control rate) and the envs
            # that are not reset at a partial reset keep their outputs; a memory stage sees every step
            per_scan, memory = split_memory(build_pipeline(self.pipeline))
            if per_scan:
                env.append_transform(NewScansOnly(*per_scan))
            for t in memory:
                env.append_transform(t)
        return env


def make_parallel_env(cfg: Mapping, num_workers: int, truth: bool = False) -> ParallelEnv:
    """``num_workers`` gate-race envs in worker processes (call under ``if __name__ == "__main__"``)."""
    if num_workers < 1:
        raise ValueError(f"num_workers must be >= 1, got {num_workers}")
    return ParallelEnv(num_workers, EnvFactory(cfg, truth), metadata_from_workers=True)
