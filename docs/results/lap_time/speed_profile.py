"""Where a lap loses time: the recorded laps' speed along the lap beside the time-optimal estimate's.

    .venv/bin/python docs/results/lap_time/speed_profile.py [--out FIG.png] LABEL=lap.mcap [LABEL=lap.mcap ...]

In: MCAP laps written by ``uav-eval ... episodes=1 record=true`` on soccer_easy. Out: ``speed_profile.png``
beside this script, or ``--out`` (speed against the distance flown, the estimate's profile of
``uav_torchrl.bench.time_optimal`` with the drag at the speed cap taken off the acceleration budget) and,
printed, each lap's time at every gate, its lap time against the estimate's, and the speed its actions
command (the norm of the action's velocity part times the 15 m/s cap) by the distance to the next gate.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from uav_torchrl.bench.time_optimal import drag_at, estimate_path, fastest_climb_fraction, tilt_limited_accel
from uav_torchrl.envs.config import TrackSource
from uav_torchrl.recording.mcap_reader import read_episode

OUT = Path(__file__).with_name("speed_profile.png")


def recorded_lap(episode: dict) -> dict:
    """Distance flown (m), speed (m/s), sim time (s) per control step, and the time of each gate passage, of an
    episode as ``read_episode`` returns it."""
    drone = episode["/tf"]["drone"]
    t = np.concatenate([[0.0], drone["t"]])
    xyz = np.concatenate([drone["translation"][:1], drone["translation"]])
    step = np.linalg.norm(np.diff(xyz, axis=0), axis=1)
    speed = step / np.maximum(np.diff(t), 1e-9)
    steps = episode["/rl/step"]
    passed = np.flatnonzero(np.diff(np.concatenate([[0], steps["gates_passed"]])) > 0)
    return {"distance": np.cumsum(step), "speed": speed, "t": t[1:], "gate_times": steps["t"][passed]}


def commanded_speed_by_gate_distance(episode: dict, edges=(0, 3, 6, 9, 12, np.inf)) -> str:
    """Median commanded speed (m/s) of the control steps in each band of distance (m) to the next gate: the
    action's velocity part (its norm clipped to 1, as the env clips it) times the recorded run's speed cap."""
    max_speed = episode["config"]["env"]["action"]["max_speed"]
    steps = episode["/rl/step"]
    gates = episode["/gates"]["gates"]
    centres = np.array([[g["x"], g["y"], g["z"]] for g in gates])
    upcoming = centres[np.clip(steps["next_gate"].astype(int), 0, len(centres) - 1)]
    distance = np.linalg.norm(upcoming - episode["/drone/pose"]["position"], axis=1)
    command = np.minimum(np.linalg.norm(steps["action"][:, :3], axis=1), 1.0) * max_speed
    bands = []
    for lo, hi in zip(edges, edges[1:]):
        inside = (distance >= lo) & (distance < hi)
        if inside.any():
            bands.append(f"{lo:g}-{hi:g} m: {np.median(command[inside]):.1f} ({inside.sum()} steps)")
    return "; ".join(bands)


def estimate_profile(max_speed: float = 15.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The estimate's arc length, speed, and time at each gate centre on soccer_easy (drag at the cap off the
    budget, the climb waypoint where the lap is fastest); its last entry is the estimate's lap time."""
    track = TrackSource("soccer_easy").track(np.random.default_rng(0))
    accel = tilt_limited_accel() - drag_at(max_speed)
    path, end = estimate_path(track, max_speed, accel, fastest_climb_fraction(track, max_speed, accel))
    at_gates, start = [], 0
    for gate in track.gates:  # the path's nearest sample to each centre, searched onwards from the last one's
        ahead = np.linalg.norm(path.positions[start:start + 400] - gate.centre, axis=1)
        start += int(np.argmin(ahead))
        at_gates.append(start)
    assert at_gates[-1] == end
    return path.arc_length[: end + 1], path.speeds[: end + 1], path.times[at_gates]


def main(args: list[str]) -> None:
    out = OUT
    if args[:1] == ["--out"] and len(args) > 1:
        out, args = Path(args[1]), args[2:]
    pairs = args
    if not pairs or any("=" not in p for p in pairs):
        raise SystemExit("usage: speed_profile.py [--out FIG.png] LABEL=lap.mcap [LABEL=lap.mcap ...]")
    s, v, gate_times = estimate_profile()
    optimum = gate_times[-1]
    print(f"estimate: lap {optimum:.2f} s; gates at {np.round(gate_times, 2).tolist()}; first gate to last "
          f"{gate_times[-1] - gate_times[0]:.2f} s")
    fig, ax = plt.subplots(figsize=(10, 4.5))
    ax.plot(s, v, "k--", lw=1.2, label=f"time-optimal estimate ({optimum:.2f} s)")
    for pair in pairs:
        label, path = pair.split("=", 1)
        episode = read_episode(path)
        lap = recorded_lap(episode)
        lap_time = lap["gate_times"][-1] if len(lap["gate_times"]) else float("nan")
        ax.plot(lap["distance"], lap["speed"], lw=1.5, label=f"{label} ({lap_time:.2f} s, {lap_time / optimum:.3f}x)")
        print(f"{label}: lap {lap_time:.2f} s = {lap_time / optimum:.3f}x the estimate's {optimum:.2f} s; "
              f"gates at {np.round(lap['gate_times'], 2).tolist()}; first gate to last "
              f"{lap['gate_times'][-1] - lap['gate_times'][0]:.2f} s; 10 m/s after "
              f"{lap['t'][np.argmax(lap['speed'] >= 10.0)]:.2f} s")
        print(f"  commanded speed by distance to the next gate: {commanded_speed_by_gate_distance(episode)}")
    ax.set_xlabel("distance flown (m)")
    ax.set_ylabel("speed (m/s)")
    ax.set_title("soccer_easy: speed along the lap")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
