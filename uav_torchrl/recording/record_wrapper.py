"""``RecordEpisodes``: a Gymnasium wrapper that records every K-th episode of a ``GateRaceEnv`` to MCAP.

It works inside collector worker processes too: each recording claims the next free index
``<out_dir>/ep_<n>.mcap`` with an exclusive file create (``<out_dir>/.claims/ep_<n>``), so workers writing
into the same folder never collide.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import gymnasium as gym

from .episode_record import git_commit, record_gym_step
from .mcap_writer import EpisodeRecorder


def claim_episode_path(out_dir: Path) -> Path:
    """The first ``ep_<n>.mcap`` in ``out_dir`` that no process has claimed yet (race-free)."""
    claims = out_dir / ".claims"
    claims.mkdir(parents=True, exist_ok=True)
    n = 0
    while True:
        try:
            os.close(os.open(claims / f"ep_{n}", os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            return out_dir / f"ep_{n}.mcap"
        except FileExistsError:
            n += 1


class RecordEpisodes(gym.Wrapper):
    """In: a ``GateRaceEnv`` (possibly wrapped), ``out_dir``, ``every`` (record episodes 0, K, 2K, ... of
    this env), ``metadata`` for each file. Out: the same env; MCAP files appear in ``out_dir``."""

    def __init__(self, env: gym.Env, out_dir: str | Path, every: int, metadata: dict | None = None):
        if every < 1:
            raise ValueError(f"record every must be >= 1 episodes, got {every}")
        super().__init__(env)
        self.out_dir, self.every = Path(out_dir), int(every)
        self.metadata = {"git_commit": git_commit(), **(metadata or {})}
        self.episode = -1
        self.recorder: EpisodeRecorder | None = None
        self._return = 0.0

    def _finish(self, info: dict | None, interrupted: bool = False) -> None:
        if self.recorder is None:
            return
        info = info or {}
        self.recorder.close({
            "return": self._return, "gates_passed": info.get("gates_passed"), "lap_time_s": info.get("lap_time_s", math.nan),
            "crash_cause": info.get("crash_cause", ""), "interrupted": "reset" if interrupted else None,
        })
        self.recorder = None

    def reset(self, **kwargs):
        self._finish(None, interrupted=True)  # an episode cut short by a reset (e.g. a batch boundary)
        obs, info = self.env.reset(**kwargs)
        self.episode += 1
        self._return = 0.0
        if self.episode % self.every == 0:
            env = self.env.unwrapped
            self.recorder = EpisodeRecorder(claim_episode_path(self.out_dir), {**self.metadata, "episode": self.episode},
                                            track=env.track, bar_width=env.params.world.gate_bar_width)
            self.recorder.set_obstacles(env.obstacles)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self.recorder is not None:
            self._return += reward
            record_gym_step(self.recorder, self.env, {**info, "obs": obs, "action": action})
            if terminated or truncated:
                self._finish(info)
        return obs, reward, terminated, truncated, info

    def close(self):
        self._finish(None, interrupted=True)
        super().close()
