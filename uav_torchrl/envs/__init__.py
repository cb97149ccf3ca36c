"""Gymnasium gate-race env, its reward terms, the baseline policy and the TorchRL factory.

The names load on first use (PEP 562): the config modules (``envs.config``, ``envs.reward``) import no torch, so
that a bad config is refused before torch, TorchRL and the simulator are imported.
"""

import importlib

_LAZY = {"GateRaceEnv": "gate_race", "BaselinePolicy": "baseline"}


def make_torchrl_env(cfg, **kwargs):
    """TorchRL ``TransformedEnv`` of the gate race: ``torchrl_env.make_torchrl_env``, imported on first
    use so that ``import uav_torchrl`` does not load torchrl."""
    from .torchrl_env import make_torchrl_env as _make

    return _make(cfg, **kwargs)


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    globals()[name] = value
    return value


__all__ = ["GateRaceEnv", "BaselinePolicy", "make_torchrl_env"]
