"""Per-scan cost of a point-cloud transform chain on real env scans, stage by stage, on one CPU thread.

The chain is built from config (``conf/transforms/``) and fed one frame at a time, as a collector worker
does: the scans come from the env flown by the baseline planner, so they hold gates and the rival.
Times are thread CPU time (what one core spends), medians over the recorded frames; the total's notes
also give the process CPU time, which is larger when a library runs helper threads (a numpy BLAS call
once spun a second core this way). With the compiled kernels loaded, the chain is also timed without them
on the same scans, interleaved, for the ratio.
"""

from __future__ import annotations

import statistics
import time

import torch
from tensordict import TensorDict

from transforms import kernels_status, kernels_switched_off

from ..envs.baseline import BaselinePolicy
from ..envs.gate_race import GateRaceEnv
from ..envs.pipeline import build_pipeline

__all__ = ["record_frames", "scan_batches", "run_chain", "bench_chain"]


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


def scan_batches(env_cfg: dict, batches: int, size: int = 16, seed: int = 0) -> list[TensorDict]:
    """``batches`` TensorDicts of batch [size] from one recorded baseline flight (``record_frames``), batch ``j``
    holding frames ``j, j + batches, ...``: scans far apart in time, as a batch of envs' are."""
    frames = record_frames(env_cfg, size * batches, seed)
    return [torch.stack(frames[j::batches]) for j in range(batches)]


def run_chain(stages: list, td: TensorDict) -> TensorDict:
    """``stages`` (``build_pipeline``'s transforms) applied in turn to a copy of ``td``."""
    td = td.clone()
    for stage in stages:
        td = stage(td)
    return td


def _time_chain(stages: list, frame: TensorDict) -> tuple[list[float], float]:
    """Each stage's thread CPU ms on a copy of ``frame``, and the process CPU ms of the whole chain."""
    td, times, p0 = frame.clone(), [], time.process_time()
    for stage in stages:
        t0 = time.thread_time()
        td = stage(td)
        times.append((time.thread_time() - t0) * 1e3)
    return times, (time.process_time() - p0) * 1e3


def bench_chain(env_cfg: dict, chain: list[dict], frames: int = 200, seed: int = 0, warmup: int = 5,
                compare_kernels: bool = True) -> list[dict]:
    """Rows ``{name, median, unit, notes}``: each stage's and the whole chain's median ms per scan.

    ``chain`` is a ``transforms`` config list (``conf/transforms/*.yaml``). The stages run as a user gets
    them: with the compiled kernels where they load (``transforms.kernels_status()``). With ``compare_kernels``
    and the kernels loaded, every scan also runs the chain with them switched off, right after, and a last
    row gives that total and the ratio (the two measured side by side on the same scans).
    """
    if not chain:
        return []
    stages = build_pipeline(chain)
    data = record_frames(env_cfg, frames + warmup, seed)
    with_kernels = kernels_status() == "loaded"
    compare = with_kernels and compare_kernels
    per_stage, totals, process_totals, off_totals = [[] for _ in stages], [], [], []
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for i, frame in enumerate(data):
            times, process = _time_chain(stages, frame)
            if compare:
                with kernels_switched_off():
                    off_times, _ = _time_chain(stages, frame)
            if i < warmup:
                continue
            for k, dt in enumerate(times):
                per_stage[k].append(dt)
            totals.append(sum(times))
            process_totals.append(process)
            if compare:
                off_totals.append(sum(off_times))
    finally:
        torch.set_num_threads(threads)
    kernels = "compiled kernels" if with_kernels else f"no compiled kernels: {kernels_status()}"
    rows = [{"name": f"chain stage {k + 1}: {entry['name']}", "median": statistics.median(per_stage[k]), "unit": "ms",
             "notes": f"per scan, thread CPU, {kernels}"} for k, entry in enumerate(chain)]
    names = " -> ".join(e["name"] for e in chain)
    main = statistics.median(totals)
    rows.append({"name": f"chain total ({names})", "median": main, "unit": "ms",
                 "notes": f"per scan, thread CPU, {len(totals)} env scans, {kernels} (process CPU "
                          f"{statistics.median(process_totals):.2f}); target <= 5 ms"})
    if compare:
        off = statistics.median(off_totals)
        rows.append({"name": "chain total, kernels switched off", "median": off, "unit": "ms",
                     "notes": f"the same scans, right after each: the numpy/torch path; {off / main:.2f}x the "
                              f"time with the kernels"})
    return rows
