"""How much exploration noise a gate tolerates: a scripted pilot that flies at the next gate from the
observation alone, with the Gaussian noise of a PPO policy added before its tanh.

    .venv/bin/python docs/results/scratch_probes/fly_at_gate.py > docs/results/scratch_probes/fly_at_gate.txt

The pilot reads the heading-frame state (``env.state_frame=heading``): it commands ``speed`` towards a
point on the gate's axis ``lead`` m before the gate (at most half the way there) and yaws to face it.
The first row reads the body-frame state the same way, as a policy's first gradient steps do: a pitched
drone sees the gate ahead "above" it, climbs, and oscillates.
Each row: 20 episodes of the scratch preset's task (soccer_easy, spawns mid-track, 20 s, start and gate
jitter, rival on); the mean gates passed per episode and how the episodes ended.
"""

import collections
import math

import numpy as np

from uav_torchrl.envs.gate_race import GateRaceEnv


def fly(speed: float, std: float, lead: float, gate_scale: float, frame: str = "heading", episodes: int = 20):
    env = GateRaceEnv(env={"spawn": "random_segment", "time_limit_s": 20.0, "state_frame": frame,
                           "gate_scales": [gate_scale], "start_jitter": {"position_m": 0.5, "yaw_deg": 10.0},
                           "gate_jitter": {"position_m": 0.3, "yaw_deg": 0.0}})
    rng = np.random.default_rng(0)
    gates, ends = [], collections.Counter()
    for ep in range(episodes):
        obs, info = env.reset(seed=ep)
        while True:
            centre, axis = obs["state"][13:16], obs["state"][16:19]
            aim = centre - axis * min(lead, max(float(centre @ axis), 0.0) * 0.5)
            v = aim / (np.linalg.norm(aim) + 1e-6) * speed / 15.0
            mean = np.arctanh(np.clip([*v, np.clip(math.atan2(aim[1], aim[0]), -1, 1)], -0.999, 0.999))
            obs, _, terminated, truncated, info = env.step(np.tanh(mean + rng.normal(0, std, 4)).astype(np.float32))
            if terminated or truncated:
                break
        gates.append(info["gates_passed"])
        ends[info["crash_cause"] or ("lost" if info["lost"] else "lap" if info["completed"] else "time")] += 1
    env.close()
    return float(np.mean(gates)), dict(ends)


if __name__ == "__main__":
    print("frame    speed  lead  gate_scale  noise_std  gates/episode  ends")
    rows = [("body", 10, 0, 1.0, 0.0)] + [("heading", 10, 0, 1.0, s) for s in (0.0, 0.1, 0.2, 0.3)] \
        + [("heading", 6, 2, 1.0, s) for s in (0.05, 0.1, 0.15)] + [("heading", 6, 2, k, 0.15) for k in (1.5, 2.0)]
    for frame, speed, lead, scale, std in rows:
        mean, ends = fly(speed, std, lead, scale, frame)
        print(f"{frame:8s} {speed:5d} {lead:5d}  {scale:10.1f}  {std:9.2f}  {mean:13.2f}  {ends}", flush=True)
