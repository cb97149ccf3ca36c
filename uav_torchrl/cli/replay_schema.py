"""Structured config of ``uav-replay`` (registered as ``replay_schema``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING


@dataclass
class ReplayConfig:
    """``uav-replay path=EPISODE.mcap``: summary, top-down PNG and optionally a video of a recorded episode."""

    path: str = MISSING  # an episode file written by uav-eval record=true (<run>/episodes/ep_<n>.mcap)
    recover: bool = False  # read what is intact in a file cut short by a hard kill instead of failing
    video: bool = False  # also write replay.mp4 (ffmpeg) or replay.gif (pillow)
    video_fps: int = 10
    video_max_frames: int = 150  # steps are subsampled to at most this many frames
    out: Optional[str] = None  # folder for the PNG/video; null = the run folder

    def __post_init__(self) -> None:
        if self.video_fps < 1 or self.video_max_frames < 1:
            raise ValueError(f"video_fps and video_max_frames must be >= 1, got {self.video_fps}, {self.video_max_frames}")


def register() -> None:
    ConfigStore.instance().store(name="replay_schema", node=ReplayConfig)
