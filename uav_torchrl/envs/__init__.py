"""Gymnasium gate-race env, its reward terms, the baseline policy and the TorchRL factory."""

from .baseline import BaselinePolicy
from .gate_race import GateRaceEnv


def make_torchrl_env(cfg, *, truth: bool = False, device="cpu", backend: str = "native"):
    """TorchRL ``TransformedEnv`` of the gate race (imports torchrl on first use; see ``torchrl_env``)."""
    from .torchrl_env import make_torchrl_env as _make

    return _make(cfg, truth=truth, device=device, backend=backend)


__all__ = ["GateRaceEnv", "BaselinePolicy", "make_torchrl_env"]
