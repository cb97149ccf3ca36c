"""One weights-file format for the transforms' networks (the denoiser, the segmentation net, the PointNet encoder).

A file is a ``torch.save`` of plain data, read with ``weights_only=True`` (nothing in it can run code)::

    {"format": "uav-torchrl-weights/1", "kind": "score_denoise" | "segment" | "pointnet_encoder",
     "config": {...constructor arguments...}, "state_dict": {...}, "settings": {...inference settings...},
     "meta": {...what it was trained on...}}

Files written before the format had a name still load: the denoiser's ``{"format": "score_denoise/1", ...}``
and the PointNet files' ``{"kind": ..., ...}`` (the shipped weights are such files, and their digests are
recorded in checkpoints, so they are read as they are, not rewritten).
"""

from __future__ import annotations

import os
from pathlib import Path

import torch
from torch import nn

__all__ = ["FORMAT", "KINDS", "save_weights", "load_weights"]

FORMAT = "uav-torchrl-weights/1"
KINDS = {  # kind -> how to make one
    "score_denoise": "uav-pretrain task=denoise",
    "segment": "uav-pretrain task=segment",
    "pointnet_encoder": "uav-pretrain task=segment",
}
_LEGACY_FORMATS = {"score_denoise/1": "score_denoise"}


def _check_kind(kind: str) -> str:
    if kind not in KINDS:
        raise ValueError(f"unknown weights kind {kind!r}; valid kinds: {sorted(KINDS)}")
    return kind


def save_weights(module: nn.Module, kind: str, path: str | os.PathLike, meta: dict | None = None,
                 settings: dict | None = None, config: dict | None = None) -> Path:
    """Write ``module``'s weights as a ``kind`` file at ``path``, atomically (a temp file, then ``os.replace``:
    a crash leaves the previous file or the new one, never a torn one). ``config``: the constructor's
    arguments, by default ``module.config`` (a dict or a method returning one); ``meta`` and ``settings``
    hold plain numbers, strings and lists."""
    _check_kind(kind)
    if config is None:
        config = module.config() if callable(module.config) else module.config
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    state = {k: v.detach().cpu().clone() for k, v in module.state_dict().items()}
    torch.save({"format": FORMAT, "kind": kind, "config": dict(config), "state_dict": state,
                "settings": dict(settings or {}), "meta": dict(meta or {})}, tmp)
    os.replace(tmp, path)
    return path


def load_weights(path: str | os.PathLike, kind: str) -> dict:
    """The ``{"kind", "config", "state_dict", "settings", "meta"}`` of a ``kind`` weights file.

    Raises ``ValueError`` with one line naming the file: missing (and how to make one), unreadable, or
    holding another kind."""
    _check_kind(kind)
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"weights file {str(path)!r} not found; train one with `{KINDS[kind]}` or pass another path")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unreadable file gets the same clear message
        reason = (str(err).strip().splitlines() or [""])[0]
        raise ValueError(f"weights file {str(path)!r} could not be read ({type(err).__name__}: {reason})") from None
    found = None
    if isinstance(blob, dict):
        found = _LEGACY_FORMATS.get(blob.get("format"), blob.get("kind"))
    if found != kind or "state_dict" not in blob or "config" not in blob:
        got = found if isinstance(blob, dict) else type(blob).__name__
        raise ValueError(f"weights file {str(path)!r} holds {got!r}, expected a {kind!r} weights file")
    return {"kind": kind, "config": blob["config"], "state_dict": blob["state_dict"],
            "settings": dict(blob.get("settings") or {}), "meta": dict(blob.get("meta") or {})}
