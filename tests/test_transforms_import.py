"""The transforms package: dependency boundary, exports, TorchRL contract, benchmark helper."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest
from torchrl.envs.transforms import Transform

import transforms

PKG = Path(transforms.__file__).parent
ALLOWED_TOP = {"torch", "tensordict", "torchrl", "numpy"} | set(sys.stdlib_module_names)
LAZY_ONLY = {"open3d"}  # benchmark/test dependency: imported inside functions only


def test_import_loads_neither_pybullet_nor_hydra():
    code = (
        "import sys, json, transforms, transforms.bench, transforms.testing; "
        "print(json.dumps(sorted(m for m in sys.modules "
        "if m.split('.')[0] in ('pybullet', 'pybullet_data', 'hydra', 'omegaconf', 'open3d', 'uav_torchrl'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def _imports(tree):
    """(top-level module, at module level?) for every import in a module's AST."""
    top_level = set(map(id, tree.body))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name.split(".")[0], id(node) in top_level
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            yield node.module.split(".")[0], id(node) in top_level


@pytest.mark.parametrize("path", sorted(PKG.glob("*.py")), ids=lambda p: p.name)
def test_modules_import_only_torch_tensordict_torchrl(path):
    tree = ast.parse(path.read_text())
    for module, at_top in _imports(tree):
        if module in LAZY_ONLY:
            assert not at_top, f"{path.name} imports {module} at module level"
        else:
            assert module in ALLOWED_TOP, f"{path.name} imports {module}"
    assert len(path.read_text().splitlines()) <= 400, f"{path.name} is over 400 lines (split it: one job per module)"


@pytest.mark.parametrize(
    "cls, fn", [("VoxelDownsample", "voxel_downsample"), ("LidarNoise", "lidar_noise"),
                ("GroundRemoval", "ransac_ground_mask")]
)
def test_exports_and_torchrl_contract(cls, fn):
    klass = getattr(transforms, cls)
    assert cls in transforms.__all__ and fn in transforms.__all__
    assert callable(getattr(transforms, fn))
    assert issubclass(klass, Transform)
    assert klass._reset is not Transform._reset  # TorchRL's _reset is a no-op (issue #2595)
    assert klass.transform_observation_spec is not Transform.transform_observation_spec
    assert klass.__doc__ and "In:" in klass.__doc__ and "Out:" in klass.__doc__


def test_bench_rows():
    from transforms.bench import bench_transforms, format_rows

    rows = bench_transforms(repeats=1, big_points=5000)
    names = [r["name"] for r in rows]
    assert any(n.startswith("voxel_downsample[") and "open3d" in n for n in names)
    assert any(n.startswith("ransac_ground_mask[") and "open3d" in n for n in names)
    for r in rows:
        assert r["median_ms"] > 0
        if "baseline" in r and r["baseline"] is not None:
            assert r["ratio"] == pytest.approx(r["baseline_median_ms"] / r["median_ms"])
    assert "median_ms" in format_rows(rows)


def test_transforms_pickle_for_worker_processes():
    import pickle

    import torch
    from tensordict import TensorDict
    from torchrl.envs import Compose

    chain = Compose(transforms.LidarNoise(seed=4), transforms.GroundRemoval(), transforms.VoxelDownsample(0.5, 32))
    copy = pickle.loads(pickle.dumps(chain))
    pts = torch.randn(2, 200, 3) * 5

    def td():
        return TensorDict({"lidar": {"points": pts.clone(), "mask": torch.ones(2, 200, dtype=torch.bool)}}, [2])

    a, b = chain(td()), copy(td())
    for key in [("lidar", "points"), ("lidar", "mask_ng"), ("lidar", "points_ds")]:
        assert torch.equal(a[key], b[key])


def test_the_app_uses_the_transforms_public_api_only():
    """uav_torchrl imports from transforms only names in ``transforms.__all__`` (and the documented
    helper modules ``transforms.bench`` and ``transforms.testing``), never a private module."""
    app = Path(__file__).resolve().parents[1] / "uav_torchrl"
    public, helpers = set(transforms.__all__), {"transforms.bench", "transforms.testing"}
    bad = []
    for path in sorted(app.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module.split(".")[0] == "transforms":
                if node.module in helpers:
                    continue
                names = [a.name for a in node.names]
                if node.module != "transforms" or not set(names) <= public:
                    bad.append(f"{path.relative_to(app)}: from {node.module} import {', '.join(names)}")
            elif isinstance(node, ast.Import):
                bad += [f"{path.relative_to(app)}: import {a.name}" for a in node.names
                        if a.name.startswith("transforms.") and a.name not in helpers]
    assert bad == [], "\n".join(bad)
