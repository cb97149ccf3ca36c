"""Run a Hydra entry point in the test process, as its command line would (no interpreter start-up:
a subprocess costs ~5-8 s of imports here, and the bad-input tables try many inputs)."""

from __future__ import annotations

import contextlib
import io
import sys


def run_main(main, *overrides: str) -> tuple[int, str]:
    """``main`` (a ``@hydra.main`` function) with ``overrides`` as its arguments: ``(exit code, stderr)``."""
    argv, err, code = sys.argv, io.StringIO(), 0
    sys.argv = ["uav-cli", *overrides]
    try:
        with contextlib.redirect_stderr(err):
            main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    finally:
        sys.argv = argv
    return code, err.getvalue()
