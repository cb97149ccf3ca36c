"""Training metrics: one CSV row per batch (flushed at once), TorchRL's loggers, and curve plots."""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..files.atomic import atomic_write_bytes  # noqa: E402
from ..files.figures import save_figure  # noqa: E402


def flat_params(config: dict, prefix: str = "") -> dict[str, Any]:
    """``{"algo.lr": 3e-4, ...}``: a nested run config as the flat key-value pairs wandb and mlflow show."""
    out: dict[str, Any] = {}
    for key, value in config.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flat_params(value, f"{name}."))
        else:
            out[name] = value if isinstance(value, (int, float, str, bool)) or value is None else str(value)
    return out


def experiment_loggers(out_dir: Path, params, run_name: str, config: dict) -> list:
    """TorchRL loggers for ``params`` (``LoggerParams``: tensorboard, wandb, mlflow), each given ``config``
    as its hyperparameters; wandb runs offline and mlflow keeps a file store in the run folder by default."""
    from torchrl.record.loggers import MLFlowLogger, TensorboardLogger, WandbLogger

    loggers = []
    if params.tensorboard:
        loggers.append(TensorboardLogger("tensorboard", log_dir=str(out_dir)))  # <run>/tensorboard
    hparams = flat_params(config)
    if params.wandb:
        wandb = WandbLogger(run_name, offline=params.wandb_mode == "offline", save_dir=str(out_dir),
                            project=params.project, log_env_packages=False)
        wandb.log_hparams(hparams)
        loggers.append(wandb)
    if params.mlflow:
        uri = params.mlflow_uri or (Path(out_dir).resolve() / "mlruns").as_uri()
        if uri.startswith("file:"):  # MLflow >= 3.7 refuses a file store unless told it is wanted
            os.environ.setdefault("MLFLOW_ALLOW_FILE_STORE", "true")
        mlflow = MLFlowLogger(params.project, tracking_uri=uri)
        import mlflow as mlflow_api

        mlflow_api.set_tag("mlflow.runName", run_name)  # the run folder's name in the MLflow UI
        mlflow.log_hparams({k: v for k, v in hparams.items() if v is not None})
        loggers.append(mlflow)
    return loggers


# metrics.csv columns of runs made before the evaluation took eval.json's names
LEGACY_COLUMNS = {"eval/return": "eval/return_mean", "eval/gates": "eval/gates_passed_mean",
                  "eval/crash_rate": "eval/collision_rate", "eval/lap_time_s": "eval/lap_time_median_s"}


def current_names(row: dict) -> dict:
    """A metrics.csv row with its columns under today's names (older runs' rows as they would be written now)."""
    return {LEGACY_COLUMNS.get(k, k): v for k, v in row.items()}


class MetricsLogger:
    """``log(frames, row)`` appends ``row`` to ``metrics.csv`` (header fixed by the first row, widened when a
    key is new) and sends its finite numbers to each of ``loggers`` (TorchRL ``Logger``s) at step ``frames``."""

    def __init__(self, out_dir: Path, loggers: list | None = None):
        self.path = Path(out_dir) / "metrics.csv"
        self.rows: list[dict] = []
        self._fields: list[str] | None = None
        self._rename = False  # an older run's columns: the file is rewritten under today's names at the next row
        if self.path.is_file():  # resuming: keep what was logged
            with self.path.open() as f:
                reader = csv.DictReader(f)
                self._fields = [LEGACY_COLUMNS.get(k, k) for k in reader.fieldnames or []]
                self._rename = self._fields != list(reader.fieldnames or [])
                self.rows = [current_names({k: float(v) if v not in ("", None) else math.nan for k, v in r.items()})
                             for r in reader]
        self.loggers = list(loggers or [])

    def log(self, frames: int, row: dict) -> None:
        row = {"frames": frames, **row}
        self.rows.append(row)
        new = [k for k in row if k not in (self._fields or [])]
        if new or self._rename:  # a new column (e.g. the first evaluation): rewrite the file with the wider header
            self._fields, self._rename = (self._fields or []) + new, False
            buf = io.StringIO()
            writer = csv.DictWriter(buf, self._fields, restval="")
            writer.writeheader()
            writer.writerows(self.rows)
            atomic_write_bytes(self.path, buf.getvalue().encode())
        else:
            with self.path.open("a", newline="") as f:
                csv.DictWriter(f, self._fields, restval="").writerow(row)
        scalars = {k: float(v) for k, v in row.items()
                   if k != "frames" and isinstance(v, (int, float)) and math.isfinite(v)}
        for logger in self.loggers:
            for key, value in scalars.items():
                logger.log_scalar(key, value, step=frames)
            flush = getattr(logger.experiment, "flush", None)  # TensorBoard's writer: on disk at each row
            if callable(flush):
                flush()

    def close(self) -> None:
        for logger in self.loggers:
            experiment = logger.experiment
            if hasattr(experiment, "finish"):  # a wandb run
                experiment.finish()
            elif hasattr(experiment, "close"):  # TensorBoard's SummaryWriter
                experiment.close()
            else:  # an mlflow ActiveRun
                import mlflow

                mlflow.end_run()


def plot_curves(rows: list[dict], out: Path, title: str = "") -> Path:
    """Return and gates/completion vs frames (the seed's Figure 3 and the race metrics), one PNG."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), dpi=110)
    frames = [r["frames"] for r in rows]

    def series(key):
        return [r.get(key, math.nan) for r in rows]

    axes[0].plot(frames, series("train/return"), label="training episodes", color="#c0392b", alpha=0.8)
    axes[0].plot(frames, series("eval/return_mean"), "o-", label="evaluation (deterministic)", color="#2c3e50", ms=3)
    axes[0].set_xlabel("frames")
    axes[0].set_ylabel("episode return")
    axes[0].legend(fontsize=8)
    axes[1].plot(frames, series("train/gates"), label="gates per episode (train)", color="#d35400")
    axes[1].plot(frames, series("eval/gates_passed_mean"), "o-", label="gates per episode (eval)", color="#7f3000", ms=3)
    ax2 = axes[1].twinx()
    ax2.plot(frames, series("eval/completion_rate"), "s--", label="lap completion (eval)", color="#27ae60", ms=3)
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_ylabel("lap completion rate")
    axes[1].set_xlabel("frames")
    axes[1].set_ylabel("gates passed")
    h1, l1 = axes[1].get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    axes[1].legend(h1 + h2, l1 + l2, fontsize=8, loc="upper left")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title)
    return save_figure(fig, out)
