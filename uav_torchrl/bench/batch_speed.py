"""Batched simulation speed (``uav-bench parts=[batch]``): the TorchRL env at N races per process against
the raw PyBullet floor at the same N, its memory, and the sync collector with the full transform chain and
the frozen PointNet policy at N envs per process against one env, side by side in one run, at the
config's LiDAR rate and at the slower rates of ``collector_lidar_rates_hz``.

Each env size runs in a fresh process (``spawn``), so the RSS reported is that of a process holding
that batch alone.
"""

from __future__ import annotations

import multiprocessing as mp

import torch

from .env_speed import median_time, raw_floor


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def _env_sizes_worker(cfg: dict, n: int, steps: int, repeats: int, seed: int, queue) -> None:
    torch.set_num_threads(1)
    from ..envs.torchrl_env import make_torchrl_env
    from ..sim import pybullet_rays

    env = make_torchrl_env(cfg, num_envs=n)
    env.set_seed(seed)
    env.rollout(5, break_when_any_done=False)  # first resets, the rival's recorded flight
    batch_steps = max(steps // n, 10)
    env_s = median_time(lambda: env.rollout(batch_steps, break_when_any_done=False), repeats) / batch_steps
    world = env.base_env.world
    floor_s = median_time(raw_floor(world, batch_steps), repeats) / batch_steps
    with pybullet_rays.switched_off():
        tuples_s = median_time(raw_floor(world, batch_steps), repeats) / batch_steps
    queue.put({"n": n, "env_s": env_s, "floor_s": floor_s, "tuples_s": tuples_s, "rss_mb": _rss_mb()})
    env.close()


def _in_process(target, *args):
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=target, args=(*args, queue))
    proc.start()
    try:
        result = queue.get(timeout=1800)
    finally:
        proc.join(timeout=60)
    return result


def bench_batch_env(cfg: dict, sizes: list[int], steps: int, repeats: int, seed: int = 0) -> list[dict]:
    """Rows: TorchRL env frames/s (random actions, partial resets, LiDAR + rival) and the raw floor per drone
    (12 stepSimulation + one chunked rayTestBatch of every env's rays per batch step, its hits read through
    PyBullet's C API as the env reads them, and read from ``pybullet.rayTestBatch``'s tuples) at each N, and RSS."""
    rows = []
    for n in sizes:
        r = _in_process(_env_sizes_worker, cfg, n, steps, repeats, seed)
        per_frame, floor = r["env_s"] / n, r["floor_s"] / n
        rows += [
            {"name": f"batched TorchRL env, N={n}", "median": 1.0 / per_frame, "unit": "frames/s",
             "notes": f"{per_frame * 1e3:.2f} ms/frame; env.rollout, random actions, one process"},
            {"name": f"raw PyBullet floor per drone, N={n}", "median": floor * 1e3, "unit": "ms",
             "notes": f"env / floor {per_frame / floor:.2f}x; hits read through PyBullet's C API"},
            {"name": f"raw PyBullet floor per drone, rayTestBatch's tuples, N={n}", "median": r["tuples_s"] / n * 1e3,
             "unit": "ms", "notes": f"env / this floor {per_frame / (r['tuples_s'] / n):.2f}x"},
            {"name": f"RSS, N={n}", "median": r["rss_mb"], "unit": "MiB", "notes": "the process after its rollouts"},
        ]
    return rows


def _collector_worker(cfg: dict, chain: list, n: int | None, frames: int, repeats: int, queue) -> None:
    torch.set_num_threads(1)
    from torchrl.collectors import Collector

    from ..envs.torchrl_env import EnvFactory
    from .train_speed import untrained_actor

    make_env = EnvFactory(cfg, pipeline=chain, num_envs=n)
    actor = untrained_actor(make_env)
    collector = Collector(make_env, actor, frames_per_batch=frames, total_frames=-1, auto_register_policy_transforms=False)
    it = iter(collector)
    next(it)  # warm-up batch (env construction, first resets)
    seconds = median_time(lambda: next(it), repeats)
    collector.shutdown()
    queue.put(frames / seconds)


def bench_batch_collector(cfg: dict, chain: list, sizes: list[int], frames: int, repeats: int,
                          lidar_rates: list[float] = ()) -> list[dict]:
    """Rows: sync-collector frames/s with ``chain`` and the policy on top, one env (``N=1``, unbatched)
    against N envs per process, each in a fresh process, with the ratio to the single env; then for each
    LiDAR rate of ``lidar_rates`` (Hz, below the control rate) one env and N envs at that rate, with their
    ratios to the single env at the config's rate and at the same LiDAR rate."""
    base = cfg.get("lidar", {}).get("rate_hz")
    rows, single = [], 0.0
    for k, hz in enumerate([base, *lidar_rates]):
        conf = cfg if hz == base else {**cfg, "lidar": {**cfg.get("lidar", {}), "rate_hz": float(hz)}}
        label = "a scan per step" if hz is None else f"LiDAR at {hz:g} Hz"
        one = _in_process(_collector_worker, conf, chain, None, frames, repeats)
        single = one if k == 0 else single
        notes = f"{1e3 / one:.2f} ms/frame; " + (f"sync Collector, {frames} frames a batch" if k == 0
                                                 else f"{one / single:.2f}x the one-env collector")
        rows.append({"name": f"collector, one env, full chain + PointNet policy, {label}", "median": one,
                     "unit": "frames/s", "notes": notes})
        for n in sizes:
            fps = _in_process(_collector_worker, conf, chain, n, frames, repeats)
            same_rate = "" if k == 0 else f", {fps / one:.2f}x one env at {hz:g} Hz"
            rows.append({"name": f"collector, N={n} envs per process, full chain + PointNet policy, {label}",
                         "median": fps, "unit": "frames/s",
                         "notes": f"{1e3 / fps:.2f} ms/frame; {fps / single:.2f}x the one-env collector{same_rate}"})
    return rows


__all__ = ["bench_batch_env", "bench_batch_collector"]
