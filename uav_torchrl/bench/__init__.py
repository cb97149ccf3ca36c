"""Speed measurements behind ``uav-bench`` (each returns rows of name, median, unit, notes)."""
