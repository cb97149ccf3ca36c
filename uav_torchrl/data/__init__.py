"""Scan datasets recorded in the simulator (format and reader in ``scans.py``, recording in ``collect.py``)."""

from .scans import FORMAT_VERSION, KEYS, SPLITS, ScanWriter, load_scans, read_meta

__all__ = ["FORMAT_VERSION", "KEYS", "SPLITS", "ScanWriter", "load_scans", "read_meta"]
