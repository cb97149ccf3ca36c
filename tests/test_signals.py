"""One owner of SIGINT/SIGTERM (``uav_torchrl.signals``): open recordings are closed first, then the run's
``Stop`` decides, and the handlers found before come back when nothing needs them."""

import os
import signal
import time

import pytest

from uav_torchrl.signals import Stop, close_on_signals, release_signals


class Recording:
    def __init__(self):
        self.closed_with = None

    def close(self, summary):
        self.closed_with = summary
        release_signals(self)  # what EpisodeRecorder.close does


def _deliver(signum):
    os.kill(os.getpid(), signum)
    time.sleep(0.05)  # the handler has run by now


def test_a_signal_closes_the_open_recordings_first_then_the_stop_decides():
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    stop = Stop(urgent=False)
    rec = Recording()
    close_on_signals(rec)
    try:
        _deliver(signal.SIGTERM)  # the PPO loop's policy: SIGTERM waits for the end of the batch
        assert rec.closed_with == {"interrupted": "SIGTERM"} and stop.requested and stop.signal_name == "SIGTERM"
        later = Recording()
        close_on_signals(later)
        with pytest.raises(KeyboardInterrupt):
            _deliver(signal.SIGINT)  # SIGINT raises, after the recording opened since is closed
        assert later.closed_with == {"interrupted": "SIGINT"}
    finally:
        stop.restore()
    assert {s: signal.getsignal(s) for s in before} == before


def test_without_a_stop_the_signal_goes_on_to_the_handler_found_before():
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        rec = Recording()
        close_on_signals(rec)
        with pytest.raises(KeyboardInterrupt):
            _deliver(signal.SIGINT)
        assert rec.closed_with == {"interrupted": "SIGINT"}
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # given back
    finally:
        signal.signal(signal.SIGINT, previous)


def test_an_ignored_signal_stays_ignored_for_recordings_but_a_stop_takes_it():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        rec = Recording()
        close_on_signals(rec)
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN  # a background job keeps ignoring it
        stop = Stop(urgent=True)
        assert signal.getsignal(signal.SIGINT) is not signal.SIG_IGN  # the run listens to Ctrl-C all the same
        with pytest.raises(KeyboardInterrupt):
            _deliver(signal.SIGINT)
        stop.restore()
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
