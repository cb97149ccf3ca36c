"""Inference-time helpers for the per-step path: weights derived once from a module's parameters, and
numpy versions of the small layers (on one env scan's arrays numpy's per-op cost is a fraction of torch's;
the matmuls go through torch, see ``matmul``)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn


class DerivedWeights:
    """A value built from a module's parameters (fused weights, numpy views), rebuilt when any of them
    changes: in place (an optimizer step, ``load_state_dict``), by replacement of a parameter (e.g.
    ``load_state_dict(assign=True)``), or by a move (``.to()``).

    ``get(module, build)`` returns ``build()``'s cached result while every parameter of ``module`` is the
    same tensor at the same version and address as when it was built. The module's tree is walked once:
    after replacing a whole submodule, call ``invalidate()``.
    """

    def __init__(self):
        self._dicts: list | None = None  # the modules' parameter dicts (walking .modules() costs ~15-30 us)
        self._key: list | None = None
        self._value: Any = None

    def get(self, module: nn.Module, build: Callable[[], Any]) -> Any:
        if self._dicts is None:
            self._dicts = [mod._parameters for mod in module.modules() if mod._parameters]
        key = [(id(p), p._version, p.data_ptr()) for d in self._dicts for p in d.values() if p is not None]
        if key != self._key:
            with torch.no_grad():
                self._value = build()
            self._key = key
        return self._value

    def invalidate(self) -> None:
        self._dicts = self._key = self._value = None


def numpy_ok(x: torch.Tensor) -> bool:
    """Whether ``x`` can go through a numpy path: a CPU float32/float64 tensor that autograd does not track,
    outside ``torch.export`` / ``torch.compile`` tracing (whose tensors hold no data)."""
    return (x.device.type == "cpu" and x.dtype in (torch.float32, torch.float64) and not x.requires_grad
            and not torch.compiler.is_compiling())


def all_true(mask: torch.Tensor) -> bool:
    """``bool(mask.all())``, without torch's reduction and host sync for a CPU tensor (~15 us a call here)."""
    return bool(mask.numpy().all()) if mask.device.type == "cpu" else bool(mask.all())


def any_true(mask: torch.Tensor) -> bool:
    """``bool(mask.any())``, likewise."""
    return bool(mask.numpy().any()) if mask.device.type == "cpu" else bool(mask.any())


def layer_arrays(linear: nn.Linear, norm: nn.Module | None = None) -> tuple:
    """``(W^T, bias or None, LayerNorm weight, bias, eps)`` as numpy views (``None`` for an Identity norm)."""
    wt = linear.weight.detach().numpy().T
    b = None if linear.bias is None else linear.bias.detach().numpy()
    if isinstance(norm, nn.LayerNorm):
        return wt, b, norm.weight.detach().numpy(), norm.bias.detach().numpy(), norm.eps
    return wt, b, None, None, 0.0


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` of 2-D numpy arrays, computed by torch. numpy's bundled OpenBLAS threads GEMMs from ~260k
    multiply-adds on (sizes a scan's head reaches), and its idle threads then spin on a core: a second core
    busy for nothing (measured: process CPU time 1.9x the thread's), which RL collector workers need.
    torch's matmul follows ``torch.set_num_threads`` and costs the same here."""
    return torch.mm(torch.from_numpy(a), torch.from_numpy(b)).numpy()


def dense_numpy(x: np.ndarray, layer: tuple, relu: bool = True) -> np.ndarray:
    """Linear -> (LayerNorm) -> (ReLU) of (N, C) ``x`` with :func:`layer_arrays`' ``layer``."""
    wt, b, g, beta, eps = layer
    y = matmul(x, wt)
    if b is not None:
        y += b
    if g is not None:
        y = layer_norm_numpy(y, g, beta, eps)
    return np.maximum(y, 0.0, out=y) if relu else y


def layer_norm_numpy(y: np.ndarray, g: np.ndarray, beta: np.ndarray, eps: float) -> np.ndarray:
    """torch's LayerNorm over the last dim (biased variance) in numpy."""
    n = y.shape[-1]  # np.add.reduce: ndarray.mean's Python wrapper costs more than the sum on these sizes
    y = y - np.add.reduce(y, axis=-1, keepdims=True) * (1.0 / n)
    var = np.add.reduce(np.square(y), axis=-1, keepdims=True) * (1.0 / n)
    y *= 1.0 / np.sqrt(var + eps)
    y *= g
    y += beta
    return y
