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


# ---- loading never runs code -------------------------------------------------------------------------------

class _RunsCode:
    """Pickles as a call to ``exec``: what a hostile checkpoint carries."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return exec, (f"open({str(self.marker)!r}, 'w').write('ran')",)


def _hostile_checkpoint(path: Path, marker: Path) -> Path:
    state = load_checkpoint(SHIPPED)
    state["extra"] = {"payload": _RunsCode(marker)}
    torch.save(state, path)
    return path


def test_a_checkpoint_carrying_a_callable_is_refused_and_the_callable_never_runs(tmp_path):
    marker = tmp_path / "ran.txt"
    path = _hostile_checkpoint(tmp_path / "hostile.pt", marker)
    with pytest.raises(ValueError, match="hostile.pt.*nothing in the file runs") as err:
        load_checkpoint(path)
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="hostile.pt"):
        load_policy(path)
    assert not marker.exists()


def test_uav_eval_refuses_a_hostile_checkpoint_in_one_line_and_runs_nothing(tmp_path):
    import subprocess
    import sys

    marker = tmp_path / "ran.txt"
    path = _hostile_checkpoint(tmp_path / "hostile.pt", marker)
    proc = subprocess.run([sys.executable, "-m", "uav_torchrl.cli.eval", f"checkpoint={path}", "episodes=1",
                           f"hydra.run.dir={tmp_path / 'run'}"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode != 0
    assert "hostile.pt" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert not marker.exists()
    assert not (tmp_path / "run" / "eval.json").exists()


@pytest.mark.parametrize("content", [b"", b"\x00" * 10, bytes(range(256)) * 40, "truncated"])
def test_random_bytes_and_truncated_files_give_one_line_errors_naming_the_file(tmp_path, content):
    path = tmp_path / "broken.pt"
    path.write_bytes(SHIPPED.read_bytes()[:5000] if content == "truncated" else content)
    with pytest.raises(ValueError, match="broken.pt") as err:
        load_checkpoint(path)
    assert "\n" not in str(err.value)


def test_a_torch_file_of_another_kind_is_named_with_its_format(tmp_path):
    torch.save({"format": "something-else", "x": torch.zeros(2)}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="format 'something-else', expected 'uav-torchrl-ppo-v1'"):
        load_checkpoint(tmp_path / "other.pt")
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(ValueError, match="format 'list'"):
        load_checkpoint(tmp_path / "list.pt")


def test_numpy_values_in_a_checkpoint_are_saved_as_plain_numbers_so_it_loads_safely(tmp_path):
    import numpy as np

    actor, critic, config = load_policy(SHIPPED)
    path = save_checkpoint(tmp_path / "c.pt", actor=actor, critic=critic, optimizer=None, frames=1, batches=1,
                           config=config, eval_summary={"completion_rate": np.float64(0.5), "laps": np.arange(3)},
                           extra={"best_eval": np.float32(1.5)})
    state = torch.load(path, weights_only=True)
    assert state["eval"] == {"completion_rate": 0.5, "laps": [0, 1, 2]} and state["extra"]["best_eval"] == 1.5
    with pytest.raises(TypeError, match="plain Python values only, got object"):
        save_checkpoint(tmp_path / "d.pt", actor=actor, critic=critic, optimizer=None, frames=1, batches=1,
                        config=config, extra={"bad": object()})
    assert not (tmp_path / "d.pt").exists()
