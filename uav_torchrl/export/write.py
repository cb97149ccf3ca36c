"""``export_policy``: write a checkpoint's ``PolicyProgram`` in each asked format into a folder, with example
inputs recorded from the checkpoint's own env, the check of every format against them, the contract and
the standalone loader.

Every file is written through a temporary name and renamed into place, and ``contract.json`` comes last: a
folder with a contract holds a complete export, and an interrupted export leaves no file that looks whole.
"""

from __future__ import annotations

import os
import platform
import shutil
import tempfile
import time
from pathlib import Path
from typing import Callable

import torch

from ..algo.checkpoint import load_checked, policy_from_state
from ..recording.episode_record import git_commit
from ..files.atomic import atomic_write_json
from .contract import build_contract
from .program import PolicyProgram, example_inputs, policy_program
from .run_policy import largest_difference, load_program

LOADER = Path(__file__).with_name("run_policy.py")


def record_examples(program: PolicyProgram, actor, train_config: dict, steps: int, seed: int) -> dict[str, torch.Tensor]:
    """``steps`` steps of the checkpoint's env (start spawn) flown by the Python policy: its raw inputs and actions."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    from ..envs.torchrl_env import EnvFactory, env_sections
    from ..models.encoder import policy_pipeline
    from ..models.config import ModelParams
    from ..params import build

    sections = env_sections(train_config)
    sections["env"] = {**sections.get("env", {}), "spawn": "start"}
    model = build(ModelParams, train_config["model"], "model")
    env = EnvFactory(sections, pipeline=policy_pipeline(train_config.get("transforms"), model))()
    try:
        env.set_seed(seed)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            td = env.rollout(steps, actor, break_when_any_done=True)
    finally:
        env.close()
    out = {"state": td["state"].float(), "action": td["action"].float().clamp(-1.0, 1.0)}
    if program.uses_lidar:
        out["points"], out["mask"] = td["lidar", "points"].float(), td["lidar", "mask"].bool()
    return out


def export_policy(checkpoint: str | Path, out: str | Path, formats: list[str], example_steps: int = 40,
                  seed: int = 0, log: Callable[[str], None] = print) -> dict:
    """Export ``checkpoint`` into ``out`` in ``formats`` (``pt2``, ``aoti``, ``onnx``); returns the contract."""
    out = Path(out)
    if (out / "contract.json").exists():
        raise FileExistsError(f"{out} already holds an exported policy (contract.json); choose another out=")
    if "onnx" in formats:
        try:
            import onnx  # noqa: F401
            import onnxruntime  # noqa: F401
            import onnxscript  # noqa: F401
        except ImportError:
            raise ValueError("formats=[..., onnx] needs onnx, onnxscript and onnxruntime: "
                             "pip install 'uav-torchrl[export]'") from None
    state, _ = load_checked(checkpoint)
    actor, _, train_config = policy_from_state(state)
    program = policy_program(actor, train_config)
    out.mkdir(parents=True, exist_ok=True)
    log(f"recording {example_steps} steps of the checkpoint's env ...")
    examples = record_examples(program, actor, train_config, example_steps, seed)
    names = ["points", "mask", "state"] if program.uses_lidar else ["state"]
    num_rays = examples["points"].shape[-2] if program.uses_lidar else 0
    inputs = example_inputs(program, num_rays, examples["state"].shape[-1])
    files, check = {"examples": "example_inputs.pt", "loader": "run_policy.py"}, {}
    with tempfile.TemporaryDirectory(dir=out, prefix=".export-") as tmp:
        tmp = Path(tmp)
        torch.save(examples, tmp / files["examples"])
        shutil.copyfile(LOADER, tmp / files["loader"])
        start = time.perf_counter()
        exported = torch.export.export(program, inputs)
        torch.export.save(exported, tmp / "policy.pt2")
        files["pt2"] = "policy.pt2"
        check["pt2"] = largest_difference(load_program(tmp / "policy.pt2", "pt2"), examples, names)
        log(f"pt2: torch.export in {time.perf_counter() - start:.1f} s, largest action difference {check['pt2']:.2e}")
        if "aoti" in formats:
            from torch._inductor import aoti_compile_and_package

            start, name = time.perf_counter(), f"policy_aoti_{platform.machine()}.pt2"
            dense = policy_program(actor, train_config, compact=False)  # see ops.segment_fixed
            aoti_compile_and_package(torch.export.export(dense, inputs), package_path=str(tmp / name))
            files["aoti"] = name
            check["aoti"] = largest_difference(load_program(tmp / name, "aoti"), examples, names)
            log(f"aoti: compiled in {time.perf_counter() - start:.1f} s, largest action difference {check['aoti']:.2e}")
        if "onnx" in formats:
            start = time.perf_counter()
            torch.onnx.export(program, inputs, dynamo=True, external_data=False, verbose=False).save(tmp / "policy.onnx")
            files["onnx"] = "policy.onnx"
            check["onnx"] = largest_difference(load_program(tmp / "policy.onnx", "onnx"), examples, names)
            log(f"onnx: exported in {time.perf_counter() - start:.1f} s, largest action difference {check['onnx']:.2e}")
        for name in files.values():
            os.replace(tmp / name, out / name)
    contract = build_contract(checkpoint, train_config, program.uses_lidar, files, check, git_commit())
    atomic_write_json(out / "contract.json", contract)
    return contract
