"""Golden trajectories of the single gate-race env, for the batched env's equivalence test.

``python -m tests.golden`` flies each scenario below in ``GateRaceEnv`` for every seed and writes
``tests/data/golden/<scenario>_seed<S>.npz``. The files were first recorded from the single env as it
was before the batched simulator existed (``ecb4f4a``), so the test compared the new code with the old one,
not with itself; the batched env matched them until the LiDAR noise became the one model of
``transforms.lidar_range_noise`` (2026-12-20), which changed the env's random streams on purpose. They
were then recorded again from the single env (the commit is in each file's ``commit`` entry); the physics
was unchanged: the first episode of ``soccer_easy`` seed 0 (no wind: no random draw during the steps) has
the same states to the last bit in both recordings.

Each file holds one env's stream: ``reset(seed=S)`` once, then ``STEPS`` steps of recorded actions, with
``reset()`` (no seed: the env's own generator goes on) after every terminated or truncated step. The
actions come from a noisy fly-to-the-next-gate rule (it reads the simulator's pose and gates), so the drone
passes gates, crashes and is reset; they are stored, and replaying them is what the test does.
"""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np

GOLDEN_DIR = Path(__file__).resolve().parent / "data" / "golden"
STEPS = 360
SEEDS = (0, 1, 2)

SCENARIOS = {
    # fixed track, rival replayed (rival.mode=auto), spawns from the start and mid-track, start jitter
    "soccer_easy": {
        "env": {"spawn": "mixed", "start_jitter": {"position_m": 0.5, "yaw_deg": 10.0}, "max_steps": 120},
        "track": "soccer_easy",
    },
    # a new random track every episode, gate jitter and wind: the rival is flown live
    "random_wind": {
        "env": {"spawn": "mixed", "gate_jitter": {"position_m": 0.3, "yaw_deg": 5.0}, "max_steps": 120,
                "world": {"wind": {"enabled": True, "steady": [1.0, -0.5, 0.0]}}},
        "track": "random",
    },
}


def heuristic_action(env, rng: np.random.Generator) -> np.ndarray:
    """Half speed towards a point before the next gate (on its axis), yaw towards the gate, plus noise."""
    state = env.agent_state()
    pos = np.asarray(state.pos)
    gate = env.track.gates[env.progress.next_gate]
    target = gate.centre - gate.normal * min(0.5 * np.linalg.norm(gate.centre - pos), 3.0) - pos
    c, s = math.cos(state.yaw), math.sin(state.yaw)
    heading = np.array([c * target[0] + s * target[1], -s * target[0] + c * target[1], target[2]])
    bearing = math.atan2(gate.y - pos[1], gate.x - pos[0])
    yaw_error = (bearing - state.yaw + math.pi) % (2 * math.pi) - math.pi
    action = np.concatenate([0.5 * heading / max(np.linalg.norm(heading), 1e-6), [np.clip(yaw_error, -1, 1)]])
    return np.clip(action + rng.normal(0.0, 0.15, 4), -1.0, 1.0).astype(np.float32)


def record(scenario: str, seed: int) -> dict[str, np.ndarray]:
    """One env's stream (see the module docstring) as arrays."""
    from uav_torchrl.envs.gate_race import GateRaceEnv

    env = GateRaceEnv(**SCENARIOS[scenario])
    rng = np.random.default_rng(1000 + seed)
    obs, info = env.reset(seed=seed)
    out: dict[str, list] = {k: [] for k in ("action", "state", "points_sum", "mask", "position", "rival_position",
                                            "reward", "terminated", "truncated", "gates_passed", "reset_state",
                                            "reset_position", "reset_points_sum", "reset_step")}

    def add_reset(obs, info, step):
        out["reset_state"].append(obs["state"])
        out["reset_position"].append(info["position"])
        out["reset_points_sum"].append(obs["lidar"]["points"].astype(np.float64).sum(0))
        out["reset_step"].append(step)

    add_reset(obs, info, 0)
    for t in range(STEPS):
        action = heuristic_action(env, rng)
        obs, reward, terminated, truncated, info = env.step(action)
        out["action"].append(action)
        out["state"].append(obs["state"])
        out["points_sum"].append(obs["lidar"]["points"].astype(np.float64).sum(0))
        out["mask"].append(np.packbits(obs["lidar"]["mask"].astype(bool)))
        out["position"].append(info["position"])
        out["rival_position"].append(info.get("rival_position", np.full(3, np.nan)))
        out["reward"].append(reward)
        out["terminated"].append(terminated)
        out["truncated"].append(truncated)
        out["gates_passed"].append(info["gates_passed"])
        if terminated or truncated:
            obs, info = env.reset()
            add_reset(obs, info, t + 1)
    env.close()
    return {k: np.asarray(v) for k, v in out.items()}


def load(scenario: str, seed: int) -> dict[str, np.ndarray]:
    with np.load(GOLDEN_DIR / f"{scenario}_seed{seed}.npz", allow_pickle=False) as data:
        return dict(data)


def main() -> None:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    for scenario in SCENARIOS:
        for seed in SEEDS:
            arrays = record(scenario, seed)
            np.savez_compressed(GOLDEN_DIR / f"{scenario}_seed{seed}.npz", commit=np.array(commit), **arrays)
            print(scenario, seed, "episodes", len(arrays["reset_step"]), "gates", int(arrays["gates_passed"].max()),
                  "terminated", int(arrays["terminated"].sum()), "truncated", int(arrays["truncated"].sum()))


if __name__ == "__main__":
    main()
