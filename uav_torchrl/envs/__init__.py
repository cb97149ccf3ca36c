"""Gymnasium gate-race env, its reward terms, the baseline policy and the TorchRL factory."""

from .baseline import BaselinePolicy
from .gate_race import GateRaceEnv


def make_torchrl_env(cfg, **kwargs):
    """TorchRL ``TransformedEnv`` of the gate race: ``torchrl_env.make_torchrl_env``, imported on first
    use so that ``import uav_torchrl`` does not load torchrl."""
    from .torchrl_env import make_torchrl_env as _make

    return _make(cfg, **kwargs)


__all__ = ["GateRaceEnv", "BaselinePolicy", "make_torchrl_env"]
