"""Latency of one policy step (one scan and state -> action) of an exported program vs the Python path.

The Python path is what the env and the actor run per step: the TorchRL transform chain on one frame (its
numpy and C fast paths included) and the actor's deterministic action. The exported paths are the
``torch.export`` program (``.pt2``, run by torch's interpreter) and, when asked, its AOTInductor build and
its ONNX file under ONNX Runtime (one intra-op thread).
The frames are the checkpoint's own env flown by its policy (``export.write.record_examples``); times are
thread CPU ms on one thread, medians over the frames, the paths interleaved frame by frame.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from ..algo.checkpoint import load_policy
from ..envs.pipeline import build_pipeline
from ..export.program import example_inputs, policy_program
from ..export.write import record_examples
from ..models.encoder import policy_pipeline
from ..models.config import ModelParams
from ..params import build


def _thread_ms(fn) -> float:
    t0 = time.thread_time()
    fn()
    return (time.thread_time() - t0) * 1e3


def bench_export(checkpoint: str | Path, formats: list[str], frames: int = 100, seed: int = 0) -> list[dict]:
    actor, _, config = load_policy(checkpoint)
    program = policy_program(actor, config)
    examples = record_examples(program, actor, config, frames, seed)
    names = ["points", "mask", "state"] if program.uses_lidar else ["state"]
    chain = build_pipeline(policy_pipeline(config.get("transforms"), build(ModelParams, config["model"], "model")))
    n = examples["action"].shape[0]

    def python_step(t: int):
        td = TensorDict({"state": examples["state"][t]}, [])
        if program.uses_lidar:
            td["lidar"] = TensorDict({"points": examples["points"][t], "mask": examples["mask"][t]}, [])
        for stage in chain:
            td = stage(td)
        return actor(td)["action"]

    inputs = example_inputs(program, examples["points"].shape[-2] if program.uses_lidar else 0, examples["state"].shape[-1])
    exported = torch.export.export(program, inputs)
    paths = {"Python (TorchRL chain + actor)": python_step}
    pt2 = exported.module()
    paths["torch.export program (.pt2)"] = lambda t: pt2(*(examples[k][t] for k in names))
    with tempfile.TemporaryDirectory() as tmp:
        if "aoti" in formats:
            from torch._inductor import aoti_compile_and_package, aoti_load_package

            dense = torch.export.export(policy_program(actor, config, compact=False), inputs)  # see ops.segment_fixed
            runner = aoti_load_package(aoti_compile_and_package(dense, package_path=str(Path(tmp) / "p.pt2")))
            paths["AOTInductor package"] = lambda t: runner(*(examples[k][t] for k in names))
        if "onnx" in formats:
            import onnxruntime

            torch.onnx.export(program, inputs, dynamo=True, verbose=False).save(Path(tmp) / "p.onnx")
            options = onnxruntime.SessionOptions()
            options.intra_op_num_threads = options.inter_op_num_threads = 1  # one thread, as the other paths
            session = onnxruntime.InferenceSession(str(Path(tmp) / "p.onnx"), options, providers=["CPUExecutionProvider"])
            feeds = [i.name for i in session.get_inputs()]
            paths["ONNX Runtime"] = lambda t: session.run(None, {f: examples[k][t].numpy() for f, k in zip(feeds, names)})
        times = {name: [] for name in paths}
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            for fn in paths.values():  # warm-up: the first call builds caches and loads kernels
                fn(0)
            for t in range(n):
                for name, fn in paths.items():
                    times[name].append(_thread_ms(lambda: fn(t)))
    python = statistics.median(times["Python (TorchRL chain + actor)"])
    rows = []
    for name, values in times.items():
        median = statistics.median(values)
        notes = f"{n} frames of {Path(checkpoint).name}" + ("" if median == python else f", {python / median:.2f}x the Python path's speed")
        rows.append({"name": f"policy step, {name}", "median": median, "unit": "ms", "notes": notes})
    return rows
