"""``NewScansOnly``: run a point-cloud chain on the new LiDAR scans only, hold its outputs in between.

A LiDAR is often slower than the control loop (10 Hz scans, 20-100 Hz control): between two scans the
env's observation repeats the last scan, and running the chain again would redo the same work (and,
with random subsampling, give the same scan a different sample). The wrapper runs its transforms on the
rows of the batch whose scan is new, and on the rows being reset at a partial reset, and writes the
previous outputs for the others, so a batch of envs pays the chain once per scan and per env.
"""

from __future__ import annotations

import torch
from tensordict import NestedKey, TensorDictBase
from torchrl.data import Composite
from torchrl.envs.transforms import Compose, Transform


class NewScansOnly(Transform):
    """Applies ``transforms`` (a chain, as ``Compose`` would) to the envs whose LiDAR scan is new.

    In: an env's tensordicts with a bool ``fresh_key`` of the batch's shape (``("lidar", "fresh")`` from
    the gate race), True where the scan was taken at this step; a step without the key counts every env
    as new. Out: the chain's ``out_keys`` for every env of the batch: computed at a step for the envs
    with a new scan, at a reset for the envs being reset (all of them without a ``"_reset"`` mask), and
    the env's outputs of its last computed scan for the others (new tensors each time, so the tensors of
    earlier steps are never written to). ``forward`` (replay buffers, standalone calls) runs the chain on
    every row. The chain's transforms are applied with ``_call`` at resets too (observation transforms).
    Batches of more than one batch dim run the chain on every row.
    """

    def __init__(self, *transforms: Transform, fresh_key: NestedKey = ("lidar", "fresh")):
        chain = Compose(*transforms)
        in_keys = [k for t in chain.transforms for k in t.in_keys]
        out_keys = list(dict.fromkeys(k for t in chain.transforms for k in t.out_keys))
        super().__init__(in_keys=list(dict.fromkeys(in_keys)), out_keys=out_keys)
        self.chain = chain
        self.fresh_key = fresh_key
        self._held: TensorDictBase | None = None  # the chain's outputs of each env's last computed scan

    # ---- TorchRL hooks --------------------------------------------------------------------------
    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._run(next_tensordict, next_tensordict.get(self.fresh_key, None))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        reset = tensordict.get("_reset", None) if tensordict is not None else None
        if reset is not None:
            reset = reset.reshape(*tensordict_reset.batch_size, -1).any(-1)
        return self._run(tensordict_reset, reset)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self.chain._call(tensordict)

    def transform_output_spec(self, output_spec: Composite) -> Composite:
        return self.chain.transform_output_spec(output_spec)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        return self.chain.transform_observation_spec(observation_spec)

    # ---- the held outputs -----------------------------------------------------------------------
    def _run(self, td: TensorDictBase, rows: torch.Tensor | None) -> TensorDictBase:
        held = self._held
        reusable = (rows is not None and held is not None and td.batch_dims <= 1
                    and held.batch_size == td.batch_size)
        if not reusable or bool(rows.all()):
            td = self.chain._call(td)
        else:
            index = rows.reshape(-1).nonzero().squeeze(-1)
            new = self.chain._call(td.select(*self.in_keys, strict=False)[index]) if len(index) else None
            for key in self.out_keys:
                value = held.get(key).clone()
                if new is not None:
                    value[index] = new.get(key)
                td.set(key, value)
        self._held = td.select(*self.out_keys).copy()  # a shallow copy: the tensors are not written to later
        return td

    def __repr__(self) -> str:
        return f"{type(self).__name__}(fresh_key={self.fresh_key}, chain={self.chain.transforms})"


__all__ = ["NewScansOnly"]
