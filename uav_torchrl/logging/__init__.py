"""Run artefacts: atomic files, plots (and, later, MCAP episodes and metrics)."""
