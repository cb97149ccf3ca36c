"""Per-scan cost of a point-cloud transform chain on real env scans, stage by stage, on one CPU thread.

The chain is built from config (``conf/transforms/``) and fed one frame at a time, as a collector worker
does: the scans come from the env flown by the baseline planner, so they hold gates and the rival.
Times are thread CPU time (what one core spends), medians over the recorded frames; the total's notes
also give the process CPU time, which is larger when a library runs helper threads (a numpy BLAS call
once spun a second core this way).
"""

from __future__ import annotations

import statistics
import time

import torch
from tensordict import TensorDict

from ..envs.baseline import BaselinePolicy
from ..envs.gate_race import GateRaceEnv
from ..envs.pipeline import build_pipeline

__all__ = ["record_frames", "bench_chain"]


def record_frames(env_cfg: dict, frames: int, seed: int = 0) -> list[TensorDict]:
    """``frames`` observations ``{lidar: {points, mask}, state}`` of a baseline flight (tensors, batch [])."""
    env = GateRaceEnv(**env_cfg)
    policy = BaselinePolicy(env)
    out = []
    try:
        obs, _ = env.reset(seed=seed)
        policy.reset()
        while len(out) < frames:
            out.append(TensorDict({
                "lidar": {"points": torch.as_tensor(obs["lidar"]["points"]),
                          "mask": torch.as_tensor(obs["lidar"]["mask"]).bool()},
                "state": torch.as_tensor(obs["state"]),
            }, []))
            obs, _, term, trunc, _ = env.step(policy())
            if term or trunc:
                obs, _ = env.reset(seed=seed + len(out))
                policy.reset()
    finally:
        env.close()
    return out


def bench_chain(env_cfg: dict, chain: list[dict], frames: int = 200, seed: int = 0, warmup: int = 5) -> list[dict]:
    """Rows ``{name, median, unit, notes}``: each stage's and the whole chain's median ms per scan.

    ``chain`` is a ``transforms`` config list (``conf/transforms/*.yaml``).
    """
    if not chain:
        return []
    stages = build_pipeline(chain)
    data = record_frames(env_cfg, frames + warmup, seed)
    per_stage = [[] for _ in stages]
    totals, process_totals = [], []
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for i, td in enumerate(data):
            td = td.clone()
            total, p0 = 0.0, time.process_time()
            for k, stage in enumerate(stages):
                t0 = time.thread_time()
                td = stage(td)
                dt = (time.thread_time() - t0) * 1e3
                total += dt
                if i >= warmup:
                    per_stage[k].append(dt)
            if i >= warmup:
                totals.append(total)
                process_totals.append((time.process_time() - p0) * 1e3)
    finally:
        torch.set_num_threads(threads)
    rows = [{"name": f"chain stage {k + 1}: {entry['name']}", "median": statistics.median(per_stage[k]), "unit": "ms",
             "notes": "per scan, thread CPU"} for k, entry in enumerate(chain)]
    rows.append({"name": "chain total (" + " -> ".join(e["name"] for e in chain) + ")",
                 "median": statistics.median(totals), "unit": "ms",
                 "notes": f"per scan, thread CPU, {len(totals)} env scans (process CPU "
                          f"{statistics.median(process_totals):.2f}); target <= 5 ms"})
    return rows
