"""Point-cloud transform chains from config: a list of ``{name: <Transform>, ...kwargs}`` entries.

``pretrained: true`` in an entry builds the transform with its ``pretrained(**kwargs)`` constructor
(shipped weights). Names are the public classes of the ``transforms`` package, and TorchRL's ``CatFrames``
(the memory of a chain's output over the last steps: it runs after the chain, at every step, see
``split_memory``).
"""

from __future__ import annotations

import transforms as T
from transforms import DENOISE_WEIGHTS, ENCODER_FILE, SEGMENT_FILE

AVAILABLE = ("LidarNoise", "VoxelDownsample", "GroundRemoval", "ScoreDenoise", "PointSegmentation", "PointNetFeatures",
             "ObstacleSectors", "CatFrames")
MEMORY = ("CatFrames",)  # stateful over steps: never inside NewScansOnly, always at the end of the chain
SHIPPED_FILES = {"ScoreDenoise": DENOISE_WEIGHTS.name, "PointSegmentation": SEGMENT_FILE, "PointNetFeatures": ENCODER_FILE}


def shipped_weights_read(spec: list[dict]) -> set[str]:
    """The ``transforms/weights`` files the chain of ``spec`` reads: those of its ``pretrained: true`` entries
    (an entry's ``shipped`` names another file than its transform's default)."""
    return {e.get("shipped", SHIPPED_FILES[e["name"]]) for e in spec if e.get("pretrained") and e.get("name") in SHIPPED_FILES}


def build_pipeline(spec: list[dict]) -> list:
    """The transforms of ``spec`` in order; unknown names or arguments raise ``ValueError``."""
    from torchrl.envs.transforms import CatFrames

    out = []
    for i, entry in enumerate(spec):
        entry = dict(entry)
        name = entry.pop("name", None)
        if name not in AVAILABLE:
            raise ValueError(f"transforms[{i}]: unknown transform {name!r}; available: {list(AVAILABLE)}")
        if name not in MEMORY and any(e.get("name") in MEMORY for e in spec[:i]):
            raise ValueError(f"transforms[{i}] ({name}) comes after a memory stage ({', '.join(MEMORY)}): those go last")
        cls = CatFrames if name == "CatFrames" else getattr(T, name)
        for keys in ("in_keys", "out_keys"):  # YAML gives nested keys as lists: TorchRL wants tuples
            if keys in entry:
                entry[keys] = [tuple(k) if isinstance(k, (list, tuple)) else k for k in entry[keys]]
        pretrained = entry.pop("pretrained", False)
        try:
            out.append(cls.pretrained(**entry) if pretrained else cls(**entry))
        except TypeError as exc:
            raise ValueError(f"transforms[{i}] ({name}): {exc}") from exc
    return out


def is_memory(transform) -> bool:
    """Whether a built stage is a memory stage (``MEMORY``: stateful over steps)."""
    return type(transform).__name__ in MEMORY


def is_truth_key(key) -> bool:
    """Whether ``key`` is one of the simulator's truth entries (``("truth", ...)``: the privileged, noise-free
    hits and labels of ``make_torchrl_env(truth=True)``), a list as in configs or a tuple as in transforms."""
    return isinstance(key, (list, tuple)) and len(key) > 1 and key[0] == "truth"


def reads_truth(spec: list[dict]) -> bool:
    """Whether an entry of ``spec`` reads the simulator's truth, so that the env must write it."""
    return any(is_truth_key(key) for entry in spec for key in (entry.get("in_keys") or []))


def split_memory(chain: list) -> tuple[list, list]:
    """``(per_scan, memory)``: the built chain's transforms that run once per new scan, and its trailing
    memory stages (``CatFrames``), which must see every step to stack the right frames."""
    cut = next((i for i, t in enumerate(chain) if is_memory(t)), len(chain))
    return chain[:cut], chain[cut:]
