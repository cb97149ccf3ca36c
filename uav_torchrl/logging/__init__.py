"""Run artefacts: atomic files, plots, metrics and MCAP episodes (``EpisodeRecorder`` writes one,
``read_episode`` reads it back as arrays per topic)."""

from .mcap_reader import TruncatedEpisodeError, read_episode
from .mcap_writer import EpisodeRecorder

__all__ = ["EpisodeRecorder", "TruncatedEpisodeError", "read_episode"]
