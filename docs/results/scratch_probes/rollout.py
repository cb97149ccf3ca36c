"""Print what a checkpoint's deterministic policy does, every K control steps, for a few episodes.

    .venv/bin/python docs/results/scratch_probes/rollout.py <checkpoint.pt> [spawn] [every K steps]

State-only checkpoints (``model=mlp transforms=none``). The env takes the run's state frame; ``spawn``
(default: the run's) is ``start`` for the evaluation's take-off, ``random_segment`` for mid-track. Rows:
the next gate's centre and the velocity in the state's frame, the action, the critic's value.
"""

import sys

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uav_torchrl.algo.checkpoint import load_checkpoint, policy_from_state
from uav_torchrl.envs.gate_race import GateRaceEnv

state = load_checkpoint(sys.argv[1])
actor, critic, config = policy_from_state(state)
spawn = sys.argv[2] if len(sys.argv) > 2 else config["env"]["spawn"]
every = int(sys.argv[3]) if len(sys.argv) > 3 else 40
env = GateRaceEnv(env={"spawn": spawn, "time_limit_s": config["env"]["time_limit_s"],
                       "state_frame": config["env"].get("state_frame", "body"),
                       "start_jitter": {"position_m": 0.5, "yaw_deg": 10.0}},
                  reward=config.get("reward"), rival={"enabled": True})
print(f"{sys.argv[1]}: {state['frames']} frames, spawn {spawn}")
for episode in range(3):
    obs, _ = env.reset(seed=episode)
    for t in range(env.params.step_limit):
        td = TensorDict({"state": torch.as_tensor(obs["state"])[None]}, batch_size=[1])
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            action = actor(td)["action"][0].numpy()
            value = critic(td)["state_value"].item()
        if t % every == 0:
            s = obs["state"]
            print(f"ep {episode} step {t:4d}  gate {np.round(s[13:16], 1)}  vel {np.round(s[0:3], 1)}  "
                  f"action {np.round(action, 2)}  value {value:.2f}")
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            print(f"ep {episode} ends at step {t}: gates {info['gates_passed']}, crash {info['crash_cause'] or '-'}, "
                  f"lost {info['lost']}")
            break
