"""Training metrics: one CSV row per batch (flushed at once), TensorBoard scalars, and curve plots."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .files import atomic_write_bytes  # noqa: E402
from .plots import save_figure  # noqa: E402


class MetricsLogger:
    """``log(frames, row)`` appends to ``metrics.csv`` (header fixed by the first row) and TensorBoard."""

    def __init__(self, out_dir: Path, tensorboard: bool = True):
        self.path = Path(out_dir) / "metrics.csv"
        self.rows: list[dict] = []
        self._fields: list[str] | None = None
        if self.path.is_file():  # resuming: keep what was logged
            with self.path.open() as f:
                reader = csv.DictReader(f)
                self._fields = reader.fieldnames
                self.rows = [{k: float(v) if v not in ("", None) else math.nan for k, v in r.items()} for r in reader]
        self.writer = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self.writer = SummaryWriter(str(Path(out_dir) / "tensorboard"))
            except ImportError:  # tensorboard is in the [logging] extra
                self.writer = None

    def log(self, frames: int, row: dict) -> None:
        row = {"frames": frames, **row}
        self.rows.append(row)
        new = [k for k in row if k not in (self._fields or [])]
        if new:  # a new column (e.g. the first evaluation): rewrite the file with the wider header
            self._fields = (self._fields or []) + new
            buf = io.StringIO()
            writer = csv.DictWriter(buf, self._fields, restval="")
            writer.writeheader()
            writer.writerows(self.rows)
            atomic_write_bytes(self.path, buf.getvalue().encode())
        else:
            with self.path.open("a", newline="") as f:
                csv.DictWriter(f, self._fields, restval="").writerow(row)
        if self.writer is not None:
            for k, v in row.items():
                if k != "frames" and isinstance(v, (int, float)) and math.isfinite(v):
                    self.writer.add_scalar(k, v, frames)
            self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


def plot_curves(rows: list[dict], out: Path, title: str = "") -> Path:
    """Return and gates/completion vs frames (the seed's Figure 3 and the race metrics), one PNG."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), dpi=110)
    frames = [r["frames"] for r in rows]

    def series(key):
        return [r.get(key, math.nan) for r in rows]

    axes[0].plot(frames, series("train/return"), label="training episodes", color="#c0392b", alpha=0.8)
    axes[0].plot(frames, series("eval/return"), "o-", label="evaluation (deterministic)", color="#2c3e50", ms=3)
    axes[0].set_xlabel("frames")
    axes[0].set_ylabel("episode return")
    axes[0].legend(fontsize=8)
    axes[1].plot(frames, series("train/gates"), label="gates per episode (train)", color="#d35400")
    axes[1].plot(frames, series("eval/gates"), "o-", label="gates per episode (eval)", color="#7f3000", ms=3)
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
