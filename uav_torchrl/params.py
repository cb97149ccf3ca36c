"""Build (nested) parameter dataclasses from plain mappings with clear errors for unknown keys."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, Mapping, TypeVar

T = TypeVar("T")


def build(cls: type[T], data: Any, where: str = "") -> T:
    """``cls(**data)`` recursively for nested dataclass fields; an instance of ``cls`` passes through.

    Unknown keys raise ``ValueError`` naming the key and the valid ones; lists become tuples where the
    field is a tuple.
    """
    if isinstance(data, cls):
        return data
    if data is None:
        return cls()
    if hasattr(data, "items") and not isinstance(data, Mapping):  # OmegaConf DictConfig
        data = dict(data.items())
    if not isinstance(data, Mapping):
        raise ValueError(f"{where or cls.__name__} must be a mapping, got {data!r}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in {where or cls.__name__}; valid keys: {sorted(names)}")
    kwargs = {}
    for key, value in data.items():
        hint = hints.get(key)
        sub = f"{where}.{key}" if where else key
        if dataclasses.is_dataclass(hint) and isinstance(hint, type):
            kwargs[key] = build(hint, value, sub)
        elif typing.get_origin(hint) is tuple and value is not None:
            kwargs[key] = tuple(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)


def to_dict(obj: Any) -> Any:
    """Dataclass (nested) -> plain dict, for logging and pickling into worker processes."""
    return dataclasses.asdict(obj) if dataclasses.is_dataclass(obj) else obj


def deep_merge(base: Mapping, overrides: Mapping) -> dict:
    """A copy of ``base`` with ``overrides`` applied, nested mappings merged key by key."""
    out = dict(base)
    for key, value in dict(overrides).items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out
