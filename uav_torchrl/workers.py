"""Worker processes that never outlive their run: a parent-death signal, and a kill that reaps."""

from __future__ import annotations

import os
import signal
import sys


def die_with_parent() -> None:
    """In a ``multiprocessing`` child (a collector or warm-start worker): ask Linux to SIGKILL this process
    when its parent dies, so a ``kill -9`` of the run leaves no worker behind. No-op in a main process
    (a training run must outlive the shell that started it) and off Linux."""
    import multiprocessing

    parent = multiprocessing.parent_process()
    if parent is None or not sys.platform.startswith("linux"):
        return
    import ctypes

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent.pid:  # the parent died before the request took effect
        os._exit(1)


def kill_processes(processes) -> None:
    """SIGKILL whatever of ``processes`` is still alive and reap it (a hung worker ignores polite requests)."""
    for proc in processes:
        try:
            if proc.exitcode is None:
                proc.kill()
                proc.join(5)
        except (ValueError, OSError, AttributeError):
            pass
