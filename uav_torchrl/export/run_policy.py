"""Run a policy exported by ``uav-export``: torch alone (onnxruntime for the .onnx file), no uav-torchrl,
Hydra, PyBullet or TorchRL. ``uav-export`` copies this file into the export folder.

    python run_policy.py [FOLDER] [--format pt2|aoti|onnx]

loads the program, runs it on the recorded example inputs and prints the largest difference to the
actions the Python policy took on them. In your own code::

    from run_policy import load_policy
    policy, contract = load_policy("FOLDER")          # the torch.export program by default
    action = policy(points, mask, state)              # or policy(state) for a state-only policy
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch


def load_policy(folder: str | Path, fmt: str = "pt2"):
    """``(callable, contract)``: the exported program of ``folder`` in format ``fmt`` (a key of the
    contract's ``files``); the callable takes the contract's inputs in order and returns the action (4,)."""
    folder = Path(folder)
    contract = json.loads((folder / "contract.json").read_text())
    files = contract["files"]
    if fmt not in files:
        raise ValueError(f"format {fmt!r} was not exported to {folder}; exported: {sorted(files)}")
    return load_program(folder / files[fmt], fmt), contract


def load_program(path: str | Path, fmt: str):
    """The callable of one exported file: ``pt2`` (torch.export), ``aoti`` (AOTInductor package) or ``onnx``."""
    if fmt == "pt2":
        return torch.export.load(path).module()
    if fmt == "aoti":
        from torch._inductor import aoti_load_package

        return aoti_load_package(str(path))
    import numpy as np
    import onnxruntime

    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    names = [i.name for i in session.get_inputs()]

    def run(*inputs: torch.Tensor) -> torch.Tensor:
        feed = {n: np.asarray(x.numpy() if isinstance(x, torch.Tensor) else x) for n, x in zip(names, inputs)}
        return torch.from_numpy(session.run(None, feed)[0])

    return run


def largest_difference(policy, examples: dict, names: list[str]) -> float:
    """The largest |action - recorded action| of ``policy`` over the recorded ``examples`` (inputs ``names``)."""
    worst = 0.0
    with torch.no_grad():
        for t in range(examples["action"].shape[0]):
            action = policy(*(examples[n][t] for n in names))
            worst = max(worst, float((action - examples["action"][t]).abs().max()))
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default=Path(__file__).resolve().parent)
    parser.add_argument("--format", default="pt2", choices=["pt2", "aoti", "onnx"])
    args = parser.parse_args()
    policy, contract = load_policy(args.folder, args.format)
    examples = torch.load(Path(args.folder) / contract["files"]["examples"], weights_only=True)
    worst = largest_difference(policy, examples, [i["name"] for i in contract["inputs"]])
    print(f"{args.format}: {examples['action'].shape[0]} recorded steps, largest difference to the Python policy's "
          f"action {worst:.2e}")


if __name__ == "__main__":
    main()
