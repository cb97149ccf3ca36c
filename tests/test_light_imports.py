"""A bad config is refused before torch loads: the entry points validate first and import the heavy parts after.

Each CLI's refusal then takes ~2 s instead of the ~10 s that torch, tensordict's ``torch._dynamo``, TorchRL and
the models cost to import; ``import transforms`` and the config modules import none of them either.
"""

import subprocess
import sys
import textwrap

import transforms

REFUSED = {  # entry point -> a bad override each
    "train": "env.spawn=sideways",
    "eval": "env.spawn=sideways",
    "dataset": "train_scans=-1",
    "bench": "parts=[nope]",
    "export": "checkpoint=/nonexistent/policy.pt",
    "pretrain": "task=juggle",
    "replay": "path=/nonexistent/episode.mcap",
}

PROBE = textwrap.dedent("""
    import importlib, json, sys
    out, refused, folder = {}, json.loads(sys.argv[1]), sys.argv[2]
    for name, override in refused.items():
        main = importlib.import_module(f"uav_torchrl.cli.{name}").main
        sys.argv = [f"uav-{name}", override, f"hydra.run.dir={folder}/{name}"]
        try:
            main()
            code = 0
        except SystemExit as exc:
            code = exc.code
        out[name] = [code, sorted(m for m in ("torch", "torchrl", "tensordict") if m in sys.modules)]
    print(json.dumps(out))
""")


def test_every_entry_point_refuses_a_bad_value_before_importing_torch(tmp_path):
    import json

    proc = subprocess.run([sys.executable, "-c", PROBE, json.dumps(REFUSED), str(tmp_path)], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result == {name: [2, []] for name in REFUSED}, result
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error: ")]
    assert len(errors) == len(REFUSED), proc.stderr[-2000:]
    for line, override in zip(errors, REFUSED.values()):
        assert override.split("=")[1].strip("[]") in line, (line, override)  # the message names the bad value


def test_transforms_load_their_modules_on_first_use():
    assert all(getattr(transforms, name) is not None for name in transforms.__all__)  # every public name resolves
    code = ("import sys, transforms; from transforms import NativeLibrary; print('torch' in sys.modules); "
            "transforms.VoxelDownsample; print('torch' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stdout.split() == ["False", "True"], proc.stderr[-2000:]
