"""Checkpoints record the shipped weights they were trained with, and loading one says when those changed."""

import json
import warnings
from pathlib import Path

import pytest
import torch

from uav_torchrl.algo.checkpoint import (
    load_checkpoint,
    load_policy,
    record_weights_validation,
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
    state.pop("weights_validated", None)  # the shipped one may have been re-evaluated with the current files
    torch.save(state, tmp_path / "old.pt")
    [message] = weights_mismatches(load_checkpoint(tmp_path / "old.pt"))
    assert "segment.pt" in message and "0123456789abcdef" in message
    with pytest.warns(UserWarning, match="segment.pt"):
        load_policy(tmp_path / "old.pt")
    assert weights_mismatches({"format": "x"}) == []  # checkpoints from before the digests: nothing to check


def test_a_re_evaluation_with_retrained_weights_is_recorded_and_then_loads_quietly(tmp_path):
    state = load_checkpoint(SHIPPED)
    trained = {**shipped_weights_digests(), "segment.pt": "0123456789abcdef"}  # trained before a retrain
    state["weights"] = trained
    state.pop("weights_validated", None)
    torch.save(state, tmp_path / "old.pt")
    [message] = weights_mismatches(load_checkpoint(tmp_path / "old.pt"))

    def eval_file(name, **fields):
        summary = {"checkpoint": str(tmp_path / "old.pt"), "episodes": 100, "completion_rate": 1.0,
                   "weights_mismatch": [message], "weights": shipped_weights_digests(), **fields}
        (tmp_path / name).write_text(json.dumps(summary))
        return tmp_path / name

    with pytest.raises(ValueError, match="not .*other.pt"):
        record_weights_validation(tmp_path / "other.pt", eval_file("a.json"))
    with pytest.raises(ValueError, match="no changed weights"):
        record_weights_validation(tmp_path / "old.pt", eval_file("b.json", weights_mismatch=[]))
    with pytest.raises(ValueError, match="evaluate again"):
        record_weights_validation(tmp_path / "old.pt", eval_file("c.json", weights=trained))
    entry = record_weights_validation(tmp_path / "old.pt", eval_file("ok.json"))
    assert entry["eval"]["completion_rate"] == 1.0 and entry["weights"] == shipped_weights_digests()
    after = load_checkpoint(tmp_path / "old.pt")
    assert after["weights"] == trained  # what it was trained with stays on record
    assert weights_mismatches(after) == []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_policy(tmp_path / "old.pt")


@pytest.mark.parametrize("name", ["ppo_pointnet_soccer_easy.pt", "ppo_pointnet_random_tracks.pt"])
def test_the_shipped_checkpoints_know_the_shipped_weights(name):
    """Retraining a transforms/weights file must come with a re-evaluation of the shipped policies."""
    assert weights_mismatches(load_checkpoint(SHIPPED.parent / name)) == []
