"""The one owner of the process's SIGINT and SIGTERM handlers.

Two kinds of clients, served by one handler in this order:

1. closers, ``close_on_signals(obj)``: anything with a ``close(summary)`` method (open MCAP recordings).
   On a signal each is closed with ``{"interrupted": "SIGINT"}`` (or SIGTERM) and forgotten, so a
   recording ends as a valid file whatever happens next. ``release_signals(obj)`` forgets one.
2. the run's stop policy, a ``Stop``: what the signal then does. ``urgent=True`` (the warm start, whose
   rounds last minutes): ``KeyboardInterrupt`` at once; otherwise (the PPO loop) SIGTERM only sets
   ``requested``, checked between batches, and SIGINT still raises. ``with stop.held():`` defers the raise
   to the end of the block, so what a block writes and the bookkeeping that names it happen together.
   A ``Stop`` sets its handlers explicitly, so SIGINT works even where the shell started the process with
   it ignored (background jobs of a non-interactive shell); ``restore()`` ends it.

Without a ``Stop`` the signal goes on as it would have: the handler found before (Python's
``KeyboardInterrupt`` for SIGINT, termination for SIGTERM); a signal that was ignored stays ignored.
The handlers are set from the main thread only (Python's rule); the previous ones come back once there
is neither a closer nor a ``Stop``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)

_closers: list[Any] = []
_stops: list["Stop"] = []
_previous: dict[int, Any] = {}  # the handlers found when this module took a signal over


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _take_over(signals, force: bool) -> None:
    """Set the handler for ``signals``; ``force`` (a ``Stop``): even where the signal is ignored or another
    handler was set after ours."""
    if not _main_thread():
        return
    for s in signals:
        current = signal.getsignal(s)
        if current is _handle:
            continue
        if s not in _previous:
            if current == signal.SIG_IGN and not force:
                continue
            _previous[s] = current
        elif not force:
            continue
        signal.signal(s, _handle)


def _give_back() -> None:
    """The previous handlers back, once nothing needs ours."""
    if _closers or _stops or not _main_thread():
        return
    for s, prev in list(_previous.items()):
        signal.signal(s, prev if prev is not None else signal.SIG_DFL)
    _previous.clear()


def _handle(signum, frame) -> None:
    name = signal.Signals(signum).name
    previous = _previous.get(signum, signal.SIG_DFL)  # read first: a closer's close() may give the handlers back
    for closer in list(_closers):
        closer.close({"interrupted": name})
    _closers.clear()
    if _stops:
        _stops[-1]._on_signal(signum, name)
        return
    _give_back()
    if callable(previous):
        previous(signum, frame)  # e.g. default_int_handler -> KeyboardInterrupt
    elif previous == signal.SIG_DFL:
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


def close_on_signals(obj: Any) -> None:
    """Close ``obj`` (``close(summary)``) on SIGINT/SIGTERM, before the signal does anything else."""
    _closers.append(obj)
    _take_over(SIGNALS, force=False)


def release_signals(obj: Any) -> None:
    """Forget ``obj``; the previous handlers return when nothing is left to serve."""
    if obj in _closers:
        _closers.remove(obj)
    _give_back()


class Stop:
    """The run's answer to SIGINT / SIGTERM (see the module docstring); ``restore()`` ends it.

    In: ``urgent`` (a signal raises ``KeyboardInterrupt`` at once; may be changed while it is active).
    Out: ``requested`` and ``signal_name`` once a signal came.
    """

    def __init__(self, urgent: bool = False):
        self.requested = False
        self.signal_name = ""
        self.urgent = urgent
        self._holding = False
        self._pending = False  # a raise deferred by held()
        _stops.append(self)
        _take_over(SIGNALS, force=True)

    def _on_signal(self, signum: int, name: str) -> None:
        self.requested, self.signal_name = True, name
        if self.urgent or signum == signal.SIGINT:
            if self._holding:
                self._pending = True
            else:
                raise KeyboardInterrupt(name)

    @contextlib.contextmanager
    def held(self):
        """A block that a signal does not cut: its ``KeyboardInterrupt`` is raised when the block ends."""
        self._holding, self._pending = True, False
        try:
            yield
        finally:
            self._holding = False
        if self._pending:
            self._pending = False
            raise KeyboardInterrupt(self.signal_name)

    def restore(self) -> None:
        if self in _stops:
            _stops.remove(self)
        _give_back()


__all__ = ["SIGNALS", "Stop", "close_on_signals", "release_signals"]
