"""Race bookkeeping: which gate is next, gates passed in order, laps and lap times."""

from __future__ import annotations

import bisect

import numpy as np

from .track import Track, gate_crossing


class RaceProgress:
    """Counts gate passages of one drone along its physics-step positions.

    In: per control step the (K+1, 3) substep positions and the sim time of the first one. Out: the
    number of gates newly passed. Only the next gate in order counts; after the last gate comes gate 0
    again, and every ``len(gates)`` passages in order complete a lap (from any starting gate). ``lap_times`` holds the time of each completed lap measured
    from the race start (t = 0) for the first lap and from the previous lap's end after that.
    """

    def __init__(self, track: Track, laps: int, physics_dt: float):
        self.track = track
        self.laps = laps
        self.physics_dt = physics_dt
        self.reset(0)

    def reset(self, next_gate: int = 0) -> None:
        self.next_gate = next_gate
        self.gates_passed = 0
        self.pass_times: list[float] = []  # sim time of each gate passage
        self.lap_times: list[float] = []
        self._lap_start = 0.0
        self.finished = False

    @property
    def laps_done(self) -> int:
        return len(self.lap_times)

    def update(self, positions: np.ndarray, t0: float) -> int:
        """Check the segments between consecutive positions; return how many gates were passed."""
        passed = 0
        start = 0
        n_gates = len(self.track.gates)
        while not self.finished and start < len(positions) - 1:
            k = gate_crossing(positions[start:-1], positions[start + 1 :], self.track.gates[self.next_gate])
            if k < 0:
                break
            start += k + 1
            passed += 1
            self.gates_passed += 1
            t = t0 + start * self.physics_dt
            self.pass_times.append(t)
            self.next_gate = (self.next_gate + 1) % n_gates
            if self.gates_passed % n_gates == 0:
                self.lap_times.append(t - self._lap_start)
                self._lap_start = t
                self.finished = self.laps_done >= self.laps
        return passed


class ReplayedProgress:
    """``RaceProgress``'s counters for a recorded flight, read off its passage times instead of recomputed."""

    def __init__(self, pass_times: tuple[float, ...], lap_times: tuple[float, ...], n_gates: int):
        self._pass_times, self._laps, self._n = pass_times, lap_times, n_gates
        self.gates_passed = 0
        self.lap_times: list[float] = []

    def advance(self, t: float) -> None:
        """Counters as they stand at sim time ``t``."""
        self.gates_passed = bisect.bisect_right(self._pass_times, t)
        self.lap_times = list(self._laps[: self.gates_passed // self._n])
