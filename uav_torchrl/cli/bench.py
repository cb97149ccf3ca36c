"""``uav-bench``: speed measurements printed as a table and written to ``<run>/bench.json``.

    uav-bench                      # env part at the default config
    uav-bench parts=[env,train,transforms]
    uav-bench steps=1000 repeats=5 rival=none
    uav-bench parts=[batch] batch_sizes=[1,4,16,64] collector_batch_sizes=[16] collector_lidar_rates_hz=[10]
    uav-bench parts=[export] export_checkpoint=checkpoints/ppo_mlp_scratch.pt export_formats=[pt2]
"""

from __future__ import annotations

import platform
import time

import hydra
from omegaconf import DictConfig

from ..files.atomic import atomic_write_json
from ..sim.lidar import LidarParams
from ..params import to_dict
from .app import CONFIG_PATH, clean_errors, run_dir
from .schema import BenchConfig, require_checkpoint, validate

PARTS = ("env", "train", "transforms", "batch", "export")


def format_table(rows: list[dict]) -> str:
    width = max(len(r["name"]) for r in rows)
    lines = [f"{'measurement':<{width}}  {'median':>10}  unit      notes", "-" * (width + 40)]
    for r in rows:
        lines.append(f"{r['name']:<{width}}  {r['median']:>10.2f}  {r['unit']:<8}  {r['notes']}")
    return "\n".join(lines)


@hydra.main(version_base=None, config_path=CONFIG_PATH, config_name="bench")
@clean_errors
def main(cfg: DictConfig) -> None:
    params = validate(cfg, BenchConfig)
    unknown = sorted(set(params.parts) - set(PARTS))
    if unknown:
        raise ValueError(f"unknown bench part(s) {unknown}; valid parts: {list(PARTS)}")
    bad = [n for n in [*params.batch_sizes, *params.collector_batch_sizes] if isinstance(n, bool) or not isinstance(n, int) or n < 1]
    if bad:
        raise ValueError(f"batch_sizes and collector_batch_sizes take integers >= 1, got {bad}")
    control_hz = to_dict(params)["env"]["world"]["control_hz"]
    for hz in params.collector_lidar_rates_hz:  # refused here, not in a bench worker minutes later
        LidarParams(rate_hz=hz).steps_per_scan(control_hz)
    if "export" in params.parts:
        require_checkpoint("export_checkpoint", params.export_checkpoint)
        bad_formats = sorted(set(params.export_formats) - {"pt2", "aoti", "onnx"})
        if bad_formats:
            raise ValueError(f"export_formats takes pt2, aoti and onnx, got {bad_formats}")
    import torch  # torch, TorchRL and the simulator load after the config is known good

    from ..bench.env_speed import bench_env
    from ..envs.torchrl_env import env_sections

    torch.set_num_threads(1)
    env_cfg = env_sections(to_dict(params))
    rows = []
    if "env" in params.parts:
        print(f"env part: {params.repeats} x {params.steps} steps ...", flush=True)
        rows += bench_env(env_cfg, params.steps, params.resets, params.repeats, params.seed)
    if "train" in params.parts:
        print("train part: collectors and PPO updates ...", flush=True)
        from ..bench.train_speed import bench_training

        pipelines = {"state-only": []}
        if params.transforms:
            pipelines["transforms chain"] = params.transforms
        rows += bench_training(env_cfg, pipelines, frames=1024, repeats=params.repeats)
    if "transforms" in params.parts:
        print("transforms part ...", flush=True)
        from transforms.bench import bench_transforms

        for r in bench_transforms(repeats=max(5, params.repeats)):
            notes = f"{r['baseline']} {r['baseline_median_ms']:.2f} ms, {r['ratio']:.2f}x faster" if r.get("baseline") else ""
            rows.append({"name": r["name"], "median": r["median_ms"], "unit": "ms", "notes": notes})
        if params.transforms:
            from ..bench.chain_speed import bench_chain

            rows += bench_chain(env_cfg, params.transforms, seed=params.seed)
    if "batch" in params.parts:
        print(f"batch part: env at N={list(params.batch_sizes)}, collector at N={list(params.collector_batch_sizes)} ...",
              flush=True)
        from ..bench.batch_speed import bench_batch_collector, bench_batch_env

        rows += bench_batch_env(env_cfg, list(params.batch_sizes), params.steps, params.repeats, params.seed)
        if params.transforms:
            rows += bench_batch_collector(env_cfg, params.transforms, list(params.collector_batch_sizes), frames=1024,
                                          repeats=params.repeats, lidar_rates=list(params.collector_lidar_rates_hz))
    if "export" in params.parts:
        print(f"export part: {params.export_checkpoint}, {list(params.export_formats)} ...", flush=True)
        from ..bench.export_speed import bench_export

        rows += bench_export(params.export_checkpoint, list(params.export_formats), seed=params.seed)
    print(format_table(rows))
    out = run_dir() / "bench.json"
    atomic_write_json(out, {
        "rows": rows,
        "config": {"steps": params.steps, "resets": params.resets, "repeats": params.repeats, "parts": list(params.parts)},
        "machine": {"python": platform.python_version(), "processor": platform.processor(), "torch_threads": 1},
        "measured_at": time.strftime("%Y-%m-%dT%H:%M:%S"),
    })
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
