"""The layers of ``uav_torchrl`` point one way: a module imports only from its own layer or the ones below it
(docs/ARCHITECTURE.md has the picture), lazy imports inside functions included."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "uav_torchrl"
# bottom to top; a layer may import every layer to its left
LAYERS = [
    {"params", "workers", "signals", "files"},  # plain values, worker processes, signal handlers, crash-safe files
    {"sim"},  # PyBullet physics, tracks, LiDAR, the rival
    {"recording"},  # MCAP episodes, fed by the env's API (it never imports the envs)
    {"envs"},  # Gymnasium and TorchRL envs, batches, the transform chains
    {"data"},  # scan datasets flown in the envs
    {"models"},  # policies, encoders, the perception nets' training
    {"algo"},  # PPO, imitation, evaluation, checkpoints, training metrics
    {"export"},  # policies as programs
    {"bench"},  # measurements of everything below
    {"analysis"},  # pictures and comparisons of runs
    {"cli"},  # the command lines
]
LEVEL = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _part(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("").parts
    return rel[0]


def _imported_parts(path: Path):
    """(line, part of uav_torchrl) of every import of another part of the package in the file at ``path``."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    package = parts if path.name == "__init__.py" else parts[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                target = base + (node.module.split(".") if node.module else [])
                names = target or [a.name for a in node.names]
                yield node.lineno, names[0]
            elif node.module and node.module.split(".")[0] == "uav_torchrl" and "." in node.module:
                yield node.lineno, node.module.split(".")[1]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("uav_torchrl."):
                    yield node.lineno, alias.name.split(".")[1]


def test_every_part_of_the_package_has_a_layer():
    parts = {_part(p) for p in ROOT.rglob("*.py")} - {"__init__"}
    assert parts <= set(LEVEL), f"parts without a layer: {sorted(parts - set(LEVEL))}"


def test_imports_go_down_the_layers_only():
    upward = []
    for path in sorted(ROOT.rglob("*.py")):
        src = _part(path)
        if src == "__init__":  # the package's own __init__ re-exports the public names
            continue
        for line, dst in _imported_parts(path):
            if dst in LEVEL and LEVEL[dst] > LEVEL[src]:
                upward.append(f"{path.relative_to(ROOT)}:{line}: {src} imports {dst}")
    assert upward == [], "\n".join(upward)
