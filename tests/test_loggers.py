"""Training metrics reach TorchRL's loggers (TensorBoard, wandb offline, MLflow file store) as written."""

import math
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from uav_torchrl.algo.metrics import MetricsLogger, experiment_loggers

ROWS = [{"train/return": 1.5 * i, "eval/completion_rate": math.nan if i == 1 else 0.25 * i} for i in range(3)]
CONFIG = {"algo": {"lr": 3e-4, "epochs": 8}, "model": {"hidden": [256, 256]}, "track": None}


def _params(**on):
    defaults = {"tensorboard": False, "wandb": False, "mlflow": False, "project": "uav-torchrl-test",
                "wandb_mode": "offline", "mlflow_uri": None}
    return SimpleNamespace(**{**defaults, **on})


def _log(out: Path, params) -> MetricsLogger:
    log = MetricsLogger(out, experiment_loggers(out, params, "run-0", CONFIG))
    for i, row in enumerate(ROWS):
        log.log(4096 * (i + 1), row)
    log.close()
    return log


def test_tensorboard_holds_each_finite_value_at_its_frame(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    _log(tmp_path, _params(tensorboard=True))
    events = EventAccumulator(str(tmp_path / "tensorboard"))
    events.Reload()
    assert [(e.step, e.value) for e in events.Scalars("train/return")] == [(4096, 0.0), (8192, 1.5), (12288, 3.0)]
    assert [e.step for e in events.Scalars("eval/completion_rate")] == [4096, 12288]  # the NaN row is left out
    assert (tmp_path / "metrics.csv").read_text().count("\n") == 4  # the CSV as before: header + 3 rows


def test_mlflow_file_store_in_the_run_folder_holds_metrics_and_params(tmp_path):
    mlflow = pytest.importorskip("mlflow")
    _log(tmp_path, _params(mlflow=True))
    client = mlflow.tracking.MlflowClient((tmp_path / "mlruns").as_uri())
    (run,) = client.search_runs([client.get_experiment_by_name("uav-torchrl-test").experiment_id])
    history = client.get_metric_history(run.info.run_id, "train/return")
    assert sorted((m.step, m.value) for m in history) == [(4096, 0.0), (8192, 1.5), (12288, 3.0)]
    assert run.data.params["algo.lr"] == "0.0003" and run.data.params["model.hidden"] == "[256, 256]"
    assert run.data.tags["mlflow.runName"] == "run-0"


def test_wandb_offline_run_is_written_into_the_run_folder(tmp_path):
    pytest.importorskip("wandb")
    _log(tmp_path, _params(wandb=True))
    (run_file,) = (tmp_path / "wandb").glob("offline-run-*/run-*.wandb")  # offline: nothing left the machine
    wanted = (b"train/return", b"eval/completion_rate", b"algo.lr")
    deadline = time.monotonic() + 30  # wandb's service process may finish writing after finish() returns (seen under load)
    while not all(w in run_file.read_bytes() for w in wanted) and time.monotonic() < deadline:
        time.sleep(0.2)
    data = run_file.read_bytes()
    assert all(w in data for w in wanted), data[:200]


def test_a_bad_logger_setting_fails_before_any_work(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "uav_torchrl.cli.train", "logger.wandb_mode=cloud",
                           f"hydra.run.dir={tmp_path / 'run'}"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "logger.wandb_mode must be one of ['offline', 'online'], got 'cloud'" in proc.stderr
    assert not (tmp_path / "run" / "metrics.csv").exists()
