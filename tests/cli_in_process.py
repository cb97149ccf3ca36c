"""Run a Hydra entry point in the test process, as its command line would (no interpreter start-up:
a subprocess costs ~5-8 s of imports here, and the bad-input tables try many inputs)."""

from __future__ import annotations

import contextlib
import io
import json
import sys
from pathlib import Path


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


def eval_in_process(*overrides: str) -> dict:
    """``uav-eval`` with ``overrides`` (one of them ``hydra.run.dir=``) run here: the eval.json it wrote."""
    from uav_torchrl.cli.eval import main

    out = next(o.split("=", 1)[1] for o in overrides if o.startswith("hydra.run.dir="))
    code, err = run_main(main, *overrides)
    assert code == 0, err[-3000:]
    return json.loads((Path(out) / "eval.json").read_text())
