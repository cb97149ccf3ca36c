"""Take a trained policy out of this package: one exported program from raw LiDAR points and the flight state
to the action (``uav-export``, docs/export.md)."""
