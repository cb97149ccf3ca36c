"""Shared Hydra plumbing: where ``conf/`` is, config validation with clean errors, the run folder."""

from __future__ import annotations

import functools
import sys
from pathlib import Path
from typing import Callable

from hydra.core.hydra_config import HydraConfig

from ..envs.config import CONF_DIR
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
        except (ValueError, TrackError, FileNotFoundError, FileExistsError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            sys.exit(2)

    return wrapper
