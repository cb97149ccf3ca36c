"""What keeps a training run safe to kill or break: a worker watchdog, finite updates, its status.

- the run's answer to SIGINT and SIGTERM is a ``Stop`` of ``uav_torchrl.signals``, the one owner of
  the process's signal handlers (it also closes open recordings first);
- ``Watchdog``: a thread that interrupts the main thread when a wait for the workers' data lasts more
  than ``timeout_s`` or a worker process died; ``failure`` then says which, for the error message.
- ``check_finite``: a non-finite loss or gradient norm raises ``TrainingDiverged`` before the optimiser
  steps, so no non-finite weights reach a checkpoint.
- ``RunStatus``: ``<run>/status.json``, the phase the run is in (warm_start, collect, update, evaluate,
  checkpoint, done), its frame counter and pid, rewritten atomically at each phase change.
"""

from __future__ import annotations

import _thread
import math
import os
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..files.atomic import atomic_write_json

if TYPE_CHECKING:
    import torch

PHASES = ("start", "warm_start", "start_collector", "collect", "update", "evaluate", "checkpoint", "done")


class TrainingDiverged(RuntimeError):
    """A loss or gradient went non-finite; the checkpoints written before stay as they were."""


class WorkerFailure(RuntimeError):
    """A worker process died or stopped sending data within the timeout."""


class Watchdog:
    """Interrupts the main thread (``KeyboardInterrupt`` there) when one of ``processes()``
    (``multiprocessing`` processes) has died, or when a wait for data, between ``arm()`` and ``rest()``,
    lasts more than ``timeout_s`` seconds; ``failure`` holds the reason. ``stop()`` ends the thread."""

    def __init__(self, timeout_s: float, processes=lambda: (), what: str = "collector"):
        self.timeout_s, self.processes, self.what = timeout_s, processes, what
        self.failure: str | None = None
        self._since: float | None = None  # when the current wait began; None while the main thread works
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="uav-watchdog", daemon=True)
        self._thread.start()

    def arm(self) -> None:
        self._since = time.monotonic()

    def rest(self) -> None:
        self._since = None

    def _watch(self) -> None:
        while not self._done.wait(1.0):
            dead = [p for p in self.processes() if _exited(p)]
            since = self._since
            if dead:
                self.failure = (f"a {self.what} worker died (pid {dead[0].pid}, exit code {dead[0].exitcode})")
            elif since is not None and time.monotonic() - since > self.timeout_s:
                self.failure = (f"no data from the {self.what} workers for {self.timeout_s:.0f} s "
                                f"(collector.worker_timeout_s): a worker hangs")
            if self.failure:
                _thread.interrupt_main()
                return

    def stop(self) -> None:
        self._done.set()


def _exited(proc) -> bool:
    """Ended with an error or a signal (a worker ending cleanly at the end of the run does not count)."""
    try:
        return proc.exitcode not in (None, 0)
    except ValueError:  # a closed multiprocessing.Process
        return False


def check_finite(loss: torch.Tensor, grad_norm: torch.Tensor, batches: int, frames: int) -> None:
    for name, value in (("loss", loss), ("gradient norm", grad_norm)):
        v = float(value.detach())
        if not math.isfinite(v):
            raise TrainingDiverged(f"non-finite {name} ({v}) in PPO batch {batches} (at {frames} frames): the run "
                                   f"stops before the update; the checkpoints written before are intact "
                                   f"(lower algo.lr or algo.max_grad_norm, then resume= from last.pt)")


class RunStatus:
    """``<run>/status.json``: ``{"phase", "frames", "batches", "pid", "time"}``; in: the run folder."""

    def __init__(self, out_dir: str | Path):
        self.path = Path(out_dir) / "status.json"
        self.phase_name = ""

    def set(self, phase: str, frames: int = 0, batches: int = 0, **extra) -> None:
        if phase not in PHASES:
            raise ValueError(f"phase must be one of {PHASES}, got {phase!r}")
        self.phase_name = phase
        atomic_write_json(self.path, {"phase": phase, "frames": frames, "batches": batches, "pid": os.getpid(),
                                      "time": round(time.time(), 3), **extra})
