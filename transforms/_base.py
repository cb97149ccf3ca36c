"""Common machinery of the point-cloud transforms: run on step, reset and ``forward``; spec helpers."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Binary, Composite, TensorSpec, Unbounded
from torchrl.envs.transforms import Transform


class CloudTransform(Transform):
    """Base class: a subclass implements ``_call(tensordict)`` once and it runs everywhere.

    TorchRL's ``Transform._reset`` is a no-op (issue #2595), so without this override a transform
    would never see the first observation of an episode. ``forward`` (used by replay buffers and
    standalone calls ``t(td)``) also routes to ``_call``, since our transforms read several keys at
    once rather than mapping one key to one key.
    """

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict)

    def extra_repr(self) -> str:  # subclasses list their parameters
        return ""

    def __repr__(self) -> str:
        params = self.extra_repr()
        params = f"{params}, " if params else ""
        return f"{type(self).__name__}({params}in_keys={self.in_keys}, out_keys={self.out_keys})"

    def _get(self, tensordict: TensorDictBase, key, required: bool = True):
        value = tensordict.get(key, None)
        if value is None and required and not self.missing_tolerance:
            raise KeyError(
                f"{type(self).__name__}: key {key!r} not found in the tensordict "
                f"(keys: {list(tensordict.keys(True, True))})"
            )
        return value

    def _in_spec(self, observation_spec: Composite, key) -> TensorSpec:
        try:
            return observation_spec[key]
        except KeyError:
            raise KeyError(
                f"{type(self).__name__}: in_key {key!r} is not in the observation spec "
                f"(keys: {list(observation_spec.keys(True, True))})"
            ) from None


def unbounded_spec(shape, dtype: torch.dtype, device) -> Unbounded:
    """Spec of a (..., M, 3) float cloud (padded entries are zeros, so no finite box is promised)."""
    return Unbounded(shape=torch.Size(shape), dtype=dtype, device=device)


def mask_spec(shape, device) -> Binary:
    """Spec of a (..., M) bool validity mask."""
    return Binary(shape=torch.Size(shape), dtype=torch.bool, device=device)


def cloud_batch_shape(spec: TensorSpec, key, name: str) -> torch.Size:
    """Leading dims of a (..., N, 3) points spec; raises if the spec is not shaped like a cloud."""
    if len(spec.shape) < 2 or spec.shape[-1] != 3:
        raise ValueError(f"{name}: the spec of {key!r} must have shape (..., N, 3), got {tuple(spec.shape)}")
    return spec.shape[:-2]
