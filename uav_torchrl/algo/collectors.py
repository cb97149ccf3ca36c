"""TorchRL collectors for training: one process, worker processes, or Ray actors."""

from __future__ import annotations

from typing import Callable

from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.weight_update import SharedMemWeightSyncScheme

from .config import CollectorParams


def make_collector(params: CollectorParams, make_env: Callable, policy, total_frames: int, device: str = "cpu"):
    """A collector yielding batches of ``params.frames_per_batch`` frames, ``[..., T]`` with time last.

    ``make_env`` must be picklable for the multi-process kinds (``import torchrl`` forces ``spawn``).
    Replay buffers are extended outside the collector (passing one into Multi* can hang).
    """
    common = dict(
        frames_per_batch=params.frames_per_batch,
        total_frames=total_frames,
        device=device,
        env_device="cpu",
        reset_at_each_iter=params.reset_each_batch,
    )
    if params.kind == "sync":
        return Collector(make_env, policy, auto_register_policy_transforms=False, **common)
    if params.kind == "multi_sync":
        scheme = SharedMemWeightSyncScheme(atomic=True)
        try:
            return MultiSyncCollector(
                [make_env] * params.workers,
                policy,
                num_threads=1,
                weight_sync_schemes={"policy": scheme},
                auto_register_policy_transforms=False,
                cat_results="stack",
                **common,
            )
        except BaseException:
            # a collector cut off while its workers start (a signal, a failed worker) leaves the scheme to its
            # __del__, which at interpreter exit blocks for ever starting a queue thread: shut it down now
            scheme.shutdown()
            raise
    from torchrl.collectors.distributed import RayCollector  # optional extra [distributed]

    return RayCollector(
        [make_env] * params.workers,
        policy,
        collector_class=Collector,
        collector_kwargs={"auto_register_policy_transforms": False},
        ray_init_config={"num_cpus": params.ray_num_cpus or params.workers, "include_dashboard": False},
        remote_configs={"num_cpus": 1, "memory": 1024**3},
        frames_per_batch=params.frames_per_batch,
        total_frames=total_frames,
        sync=True,
    )
