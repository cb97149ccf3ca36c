"""The top of the library: pictures of runs (``plots``: top-down paths, scans) and comparisons across runs
(``compare``: ``uav-compare``'s tables and curves)."""
