"""The bottom layer: files that a crash, ``kill -9`` or Ctrl-C never leaves half written (``atomic``), the
one-run-per-folder lock (``run_lock``) and pictures written the same way (``figures``). Imports nothing
of the package."""
