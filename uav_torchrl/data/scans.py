"""The scan dataset format: a directory of two TensorDict memmaps (``train/``, ``val/``) and ``meta.json``.

Layout (``FORMAT_VERSION`` 1; readers such as the segmentation and denoising trainers rely on it)::

    <dataset>/
      meta.json          seed, config, counts, label histogram, R, per-episode seeds and track fingerprints
      train/             TensorDict.memmap_ with batch [N_train]
      val/               same keys, other episodes AND other random-track seeds than train

Keys of each split (R = rays per scan):

=================  ============  =========  ==================================================
key                shape         dtype      meaning
=================  ============  =========  ==================================================
``points``         (N, R, 3)     float32    noisy body-frame scan, metres; zeros where mask False
``mask``           (N, R)        bool       the ray returned a point
``truth_points``   (N, R, 3)     float32    noise-free body-frame points; zeros for no hit
``truth_labels``   (N, R)        int64      0 background, 1 gate, 2 drone, 3 obstacle, -1 no hit
``pose``           (N, 7)        float32    drone world position (3) + quaternion x, y, z, w (4)
``episode``        (N,)          int64      episode index, unique over both splits
=================  ============  =========  ==================================================

``ScanWriter`` preallocates both splits in a hidden temporary folder next to the destination, fills them
scan by scan and renames the folder at ``close()``: a crash or Ctrl-C never leaves a dataset with a valid
name, and an existing dataset is never touched unless ``overwrite=True`` (then it is replaced atomically
enough: moved aside, renamed, removed).
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict

from ..files.atomic import atomic_write_json

FORMAT_VERSION = 1
SPLITS = ("train", "val")
NUM_LABELS = 4  # 0 background, 1 gate, 2 drone, 3 obstacle (-1 = no hit)


def _spec(rays: int) -> dict[str, tuple[tuple[int, ...], torch.dtype]]:
    return {
        "points": ((rays, 3), torch.float32),
        "mask": ((rays,), torch.bool),
        "truth_points": ((rays, 3), torch.float32),
        "truth_labels": ((rays,), torch.int64),
        "pose": ((7,), torch.float32),
        "episode": ((), torch.int64),
    }


KEYS = tuple(_spec(1))


class ScanWriter:
    """Writes a dataset directory in the format above; use as a context manager.

    In: ``ScanWriter(path, rays=R, counts={"train": N_train, "val": N_val}, overwrite=False)``, then
    ``add(split, points, mask, truth_points, truth_labels, pose, episode)`` once per scan (numpy arrays of
    the shapes in the table, without the N dim) until each split is full, then ``close(meta)``.
    Out: ``close`` writes ``meta.json`` and renames the temporary folder to ``path``; returns ``path``.
    Leaving the ``with`` block on an exception (Ctrl-C included) deletes the temporary folder.
    """

    def __init__(self, path: str | Path, rays: int, counts: dict[str, int], overwrite: bool = False):
        self.path = Path(path).absolute()
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"dataset {self.path} already exists (pass overwrite=true to replace it)")
        for split in SPLITS:
            if int(counts.get(split, 0)) < 1:
                raise ValueError(f"counts[{split!r}] must be >= 1, got {counts.get(split)}")
        self.rays, self.overwrite = int(rays), overwrite
        self.counts = {s: int(counts[s]) for s in SPLITS}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".tmp"))
        self.filled = dict.fromkeys(SPLITS, 0)
        self.labels = {s: np.zeros(NUM_LABELS + 1, np.int64) for s in SPLITS}  # index 0 = no hit
        self.tds: dict[str, TensorDict] = {}
        for split in SPLITS:
            n = self.counts[split]
            empty = TensorDict({k: torch.empty((n, *shape), dtype=dt) for k, (shape, dt) in _spec(self.rays).items()}, [n])
            self.tds[split] = empty.memmap_like(self.tmp / split)
        self.closed = False

    def full(self, split: str) -> bool:
        return self.filled[split] >= self.counts[split]

    def add(self, split: str, points, mask, truth_points, truth_labels, pose, episode: int) -> None:
        if self.full(split):
            raise IndexError(f"split {split!r} is full ({self.counts[split]} scans)")
        i, td = self.filled[split], self.tds[split]
        labels = np.asarray(truth_labels, np.int64)
        if points.shape != (self.rays, 3) or labels.shape != (self.rays,):
            raise ValueError(f"a scan must have {self.rays} rays, got points {points.shape}, labels {labels.shape}")
        td["points"][i] = torch.from_numpy(np.asarray(points, np.float32))
        td["mask"][i] = torch.from_numpy(np.asarray(mask) != 0)
        td["truth_points"][i] = torch.from_numpy(np.asarray(truth_points, np.float32))
        td["truth_labels"][i] = torch.from_numpy(labels)
        td["pose"][i] = torch.from_numpy(np.asarray(pose, np.float32))
        td["episode"][i] = int(episode)
        self.labels[split] += np.bincount(labels + 1, minlength=NUM_LABELS + 1)
        self.filled[split] = i + 1

    def label_histogram(self) -> dict[str, dict[str, int]]:
        names = ("no_hit", "background", "gate", "drone", "obstacle")
        return {s: dict(zip(names, map(int, self.labels[s]))) for s in SPLITS}

    def close(self, meta: dict[str, Any]) -> Path:
        missing = {s: self.counts[s] - self.filled[s] for s in SPLITS if not self.full(s)}
        if missing:
            raise RuntimeError(f"dataset incomplete, scans missing per split: {missing}")
        full_meta = {
            "format_version": FORMAT_VERSION,
            "rays": self.rays,
            "keys": list(KEYS),
            "counts": dict(self.counts),
            "label_histogram": self.label_histogram(),
            **meta,
        }
        atomic_write_json(self.tmp / "meta.json", full_meta)
        self.tds.clear()
        old = None
        if self.path.exists():  # overwrite=True: move the old one aside first
            old = Path(tempfile.mkdtemp(dir=self.path.parent, prefix=f".{self.path.name}.", suffix=".old"))
            old.rmdir()
            self.path.rename(old)
        self.tmp.chmod(0o755)  # mkdtemp makes it private
        self.tmp.rename(self.path)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        self.closed = True
        return self.path

    def abort(self) -> None:
        self.tds.clear()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self) -> "ScanWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if not self.closed:
            self.abort()


def read_meta(path: str | Path) -> dict:
    """The ``meta.json`` of a dataset directory (``FileNotFoundError`` with a hint if it is not one)."""
    path = Path(path)
    meta = path / "meta.json"
    if not meta.is_file():
        raise FileNotFoundError(f"{path} is not a scan dataset (no meta.json; make one with uav-dataset)")
    return json.loads(meta.read_text())


def load_scans(path: str | Path, split: str = "train") -> TensorDict:
    """Open one split of a dataset as a memory-mapped TensorDict of batch [N] (keys: see the module doc).

    In: ``path`` a dataset directory written by ``ScanWriter`` / ``uav-dataset``; ``split`` "train" or "val".
    Out: a TensorDict (memmap-backed, read lazily) with ``points, mask, truth_points, truth_labels, pose,
    episode``. Raises ``FileNotFoundError`` / ``ValueError`` with what is wrong.
    """
    if split not in SPLITS:
        raise ValueError(f"split must be one of {list(SPLITS)}, got {split!r}")
    meta = read_meta(path)
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path}: dataset format {meta.get('format_version')!r}, this code reads {FORMAT_VERSION}")
    split_dir = Path(path) / split
    if not split_dir.is_dir():
        raise FileNotFoundError(f"{path} has no {split}/ split")
    td = TensorDict.load_memmap(split_dir, allow_pickle=False)  # a dataset never runs code
    missing = sorted(set(KEYS) - set(td.keys()))
    if missing:
        raise ValueError(f"{split_dir}: missing keys {missing}")
    return td
