"""The built wheel carries everything the package reads at run time, and its CLIs run from another folder.

The wheel is installed with ``pip install --no-deps --target`` (its dependencies are this venv's), and the
commands run with only that folder ahead of the venv on ``sys.path``, from a folder that is not the source
tree: a config, track, weight or C source read from the checkout instead of the package would fail here.
"""

import json
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

# one xdist worker runs this module (--dist loadgroup): the wheel is built once, and two builds at once in
# the same source tree collide in its build/ folder ("File exists: build/bdist...")
pytestmark = pytest.mark.xdist_group("wheel")

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_CONF = ROOT / "uav_torchrl" / "conf"


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "--no-build-isolation", "-q", "-w", str(out)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    (path,) = out.glob("uav_torchrl-*.whl")
    return path


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    target = tmp_path_factory.mktemp("site")
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q", "--target", str(target), str(wheel)],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return target


def _run(installed: Path, args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(installed)}
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_the_wheel_holds_every_config_weight_and_c_source(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    configs = {f"uav_torchrl/conf/{p.relative_to(PACKAGE_CONF).as_posix()}" for p in PACKAGE_CONF.rglob("*.yaml")}
    assert configs and configs <= names, sorted(configs - names)
    assert "uav_torchrl/conf/track/held_out/kidney.yaml" in names
    weights = {f"transforms/weights/{p.name}" for p in (ROOT / "transforms" / "weights").glob("*.pt")}
    assert weights and weights <= names
    assert {"transforms/_kernels.c", "uav_torchrl/sim/_flight.c"} <= names
    entry_points = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert {"uav-train", "uav-eval", "uav-export"} <= set(re.findall(r"^(uav-[a-z]+) =", entry_points, re.M))
    assert not any(n.startswith(("tests/", "checkpoints/", "runs/")) for n in names)


def test_installed_package_is_the_one_imported(installed, tmp_path):
    proc = _run(installed, [sys.executable, "-c", "import uav_torchrl, transforms; print(uav_torchrl.__file__); "
                                                  "print(transforms.__file__)"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert all(Path(line).is_relative_to(installed) for line in proc.stdout.split())


def test_uav_eval_from_the_wheel_laps_with_the_baseline_in_another_folder(installed, tmp_path):
    proc = _run(installed, [str(installed / "bin" / "uav-eval"), "checkpoint=baseline", "episodes=1", "plot=false",
                            "hydra.run.dir=out"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((tmp_path / "out" / "eval.json").read_text())
    assert summary["completion_rate"] == 1.0


def test_a_named_held_out_track_resolves_from_the_wheel(installed, tmp_path):
    code = "from uav_torchrl.envs.config import TrackSource; print(len(TrackSource('held_out/kidney').fixed.gates))"
    proc = _run(installed, [sys.executable, "-c", code], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert int(proc.stdout) >= 3


def test_the_readme_transforms_example_runs_from_the_wheel(installed, tmp_path):
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text[text.index("## Transforms"):], re.S).group(1)
    proc = _run(installed, [sys.executable, "-c", code], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]


@pytest.mark.slow  # ~2 min: a shortened experiment=quick run from the wheel
def test_uav_train_quick_from_the_wheel(installed, tmp_path):
    proc = _run(installed, [str(installed / "bin" / "uav-train"), "experiment=quick", "collector.total_frames=8192",
                            "algo.warm_start.frames=1000", "algo.warm_start.rounds=1", "train.eval_episodes=1",
                            "hydra.run.dir=out"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "out" / "checkpoints" / "last.pt").exists()
