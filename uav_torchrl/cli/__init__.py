"""Thin Hydra entry points; the only layer that reads Hydra configs and lays out run folders."""
