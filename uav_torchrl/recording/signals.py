"""Close open recorders validly on SIGINT / SIGTERM, then let the signal go on as it would have.

``close_on_signals(rec)`` registers anything with a ``close(summary)`` method; the first registration
(from the main thread) installs handlers for SIGINT and SIGTERM, unless a signal is ignored (SIG_IGN).
On a signal every registered object is closed with ``{"interrupted": "SIGINT"}`` (or SIGTERM), the
previous handlers come back and the signal is passed on: Python's SIGINT handler raises
KeyboardInterrupt; a default SIGTERM terminates the process. ``release_signals(rec)`` unregisters, and
restores the previous handlers once nothing is registered.
"""

from __future__ import annotations

import os
import signal
import threading
from typing import Any

_OPEN: list[Any] = []
_PREVIOUS: dict[int, Any] = {}
SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _on_signal(signum, frame) -> None:
    previous = _PREVIOUS.get(signum, signal.SIG_DFL)
    for rec in list(_OPEN):
        rec.close({"interrupted": signal.Signals(signum).name})
    _restore()
    if callable(previous):
        previous(signum, frame)  # e.g. default_int_handler -> KeyboardInterrupt
    elif previous == signal.SIG_DFL:
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


def _restore() -> None:
    if not _main_thread():
        return
    for s, prev in list(_PREVIOUS.items()):
        signal.signal(s, prev if prev is not None else signal.SIG_DFL)
    _PREVIOUS.clear()


def close_on_signals(rec: Any) -> None:
    """Register ``rec`` (has ``close(summary)``) to be closed on SIGINT/SIGTERM."""
    _OPEN.append(rec)
    if _PREVIOUS or not _main_thread():
        return
    for s in SIGNALS:
        prev = signal.getsignal(s)
        if prev != signal.SIG_IGN:
            _PREVIOUS[s] = prev
            signal.signal(s, _on_signal)


def release_signals(rec: Any) -> None:
    """Unregister ``rec``; the previous handlers return when nothing is registered."""
    if rec in _OPEN:
        _OPEN.remove(rec)
    if not _OPEN:
        _restore()
