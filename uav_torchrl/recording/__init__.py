"""Recorded episodes: MCAP files with Foxglove schemas (``EpisodeRecorder`` writes one, ``read_episode``
reads it back as arrays per topic), the Gymnasium wrapper that records training episodes, and closing a
recording validly on SIGINT/SIGTERM. Fed by the env's API (``agent_state()``, ``rival_state()``, info),
it imports nothing of ``envs``: the envs layer sits above it."""

from .mcap_reader import TruncatedEpisodeError, read_episode
from .mcap_writer import EpisodeRecorder

__all__ = ["EpisodeRecorder", "TruncatedEpisodeError", "read_episode"]
