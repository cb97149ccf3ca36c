"""Checkpoints record the shipped weights they were trained with, and loading one says when those changed."""

import warnings
from pathlib import Path

import pytest
import torch

from uav_torchrl.algo.checkpoint import (
    load_checkpoint,
    load_policy,
    save_checkpoint,
    shipped_weights_digests,
    weights_mismatches,
)

SHIPPED = Path(__file__).resolve().parents[1] / "checkpoints" / "ppo_pointnet_soccer_easy.pt"


def test_a_saved_checkpoint_records_the_shipped_weights_and_loads_quietly(tmp_path):
    actor, critic, config = load_policy(SHIPPED)
    path = save_checkpoint(tmp_path / "c.pt", actor=actor, critic=critic, optimizer=None, frames=1, batches=1,
                           config=config)
    digests = shipped_weights_digests()
    assert {"denoise.pt", "segment.pt", "pointnet_encoder.pt"} <= set(digests)
    assert load_checkpoint(path)["weights"] == digests
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_policy(path)


def test_changed_weights_are_named_when_the_checkpoint_loads(tmp_path):
    state = load_checkpoint(SHIPPED)
    state["weights"] = {**shipped_weights_digests(), "segment.pt": "0123456789abcdef"}
    torch.save(state, tmp_path / "old.pt")
    [message] = weights_mismatches(load_checkpoint(tmp_path / "old.pt"))
    assert "segment.pt" in message and "0123456789abcdef" in message
    with pytest.warns(UserWarning, match="segment.pt"):
        load_policy(tmp_path / "old.pt")
    assert weights_mismatches({"format": "x"}) == []  # checkpoints from before the digests: nothing to check
