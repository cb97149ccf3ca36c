"""Shared Hydra plumbing: where ``conf/`` is, config validation with clean errors, the run folder."""

from __future__ import annotations

import functools
import sys
from pathlib import Path
from typing import Any, Callable

from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from ..algo.guard import TrainingDiverged, WorkerFailure
from ..envs.config import CONF_DIR
from ..files.run_lock import RunFolderInUse, RunLock
from ..sim.track import TrackError
from . import schema

schema.register()
CONFIG_PATH = str(CONF_DIR)


def run_dir() -> Path:
    return Path(HydraConfig.get().runtime.output_dir)


def clean_errors(fn: Callable) -> Callable:
    """Turn configuration mistakes into a one-line message and exit code 2 instead of a traceback."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (ValueError, TrackError, FileNotFoundError, FileExistsError, RunFolderInUse) as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
        except (TrainingDiverged, WorkerFailure) as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(1)
        except OSError as exc:  # a full disk, a file-size limit, a folder made read-only mid-run
            print(f"error: could not write the run's files: {exc} (files written before are intact)", file=sys.stderr)
            sys.exit(1)

    return wrapper


class RunFolderLock(Callback):
    """Hydra callback (``hydra.callbacks`` of every app's yaml): takes the run folder's ``RunLock`` before
    Hydra writes anything into it (``.hydra/``, the log), so two runs never share a folder; an unwritable
    folder is refused the same way. Multirun locks the sweep folder."""

    def __init__(self) -> None:
        self._lock: RunLock | None = None

    def _take(self, folder: str) -> None:
        try:
            self._lock = RunLock(folder)
        except RunFolderInUse as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)
        except OSError as exc:
            print(f"error: run folder {folder} is not writable: {exc.strerror or exc} (choose another hydra.run.dir=)",
                  file=sys.stderr)
            sys.exit(2)

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._take(config.hydra.run.dir)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._take(config.hydra.sweep.dir)

    def _release(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def on_run_end(self, config: DictConfig, **kwargs: Any) -> None:
        self._release()

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        self._release()
