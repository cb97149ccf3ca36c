"""Pictures written atomically: a crash keeps the old picture or the new one."""

from __future__ import annotations

import io
from pathlib import Path

from .atomic import atomic_write_bytes


def save_figure(fig, out: str | Path) -> Path:
    """Write a matplotlib figure as a PNG, atomically (a crash keeps the old picture), and close it."""
    import matplotlib.pyplot as plt  # noqa: PLC0415 - the figure's maker has loaded matplotlib already

    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(out, buf.getvalue())
