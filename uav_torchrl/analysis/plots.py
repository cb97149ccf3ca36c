"""Pictures of runs: a top-down view of the pitch, the gates and the flown paths."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..sim.track import Track  # noqa: E402
from ..files.figures import save_figure  # noqa: E402


def plot_topdown(
    track: Track,
    paths: Sequence[np.ndarray],
    out: str | Path,
    rival_paths: Sequence[np.ndarray] = (),
    field_size: tuple[float, float] = (105.0, 68.0),
    title: str = "",
    labels: Sequence[str] | None = None,
    obstacles: Sequence = (),
) -> Path:
    """Save a PNG: pitch outline, gates (bar across the opening, arrow = flight direction, index), the
    obstacles' footprints (grey; a moving one's whole sweep, hatched), paths."""
    fig, ax = plt.subplots(figsize=(10, 6.8), dpi=110)
    fx, fy = field_size
    ax.add_patch(plt.Rectangle((-fx / 2, -fy / 2), fx, fy, fill=True, color="#e8f4e4", zorder=0))
    ax.plot([0, 0], [-fy / 2, fy / 2], color="white", lw=2, zorder=1)
    ax.add_patch(plt.Circle((0, 0), 9.15, fill=False, color="white", lw=2, zorder=1))
    for i, g in enumerate(track.gates):
        half = 0.5 * g.size * g.lateral
        a, b = g.centre - half, g.centre + half
        ax.plot([a[0], b[0]], [a[1], b[1]], color="#d35400", lw=3, zorder=3)
        ax.arrow(g.x, g.y, 1.5 * g.normal[0], 1.5 * g.normal[1], head_width=0.6, color="#d35400", zorder=3)
        ax.annotate(str(i), (g.x, g.y), textcoords="offset points", xytext=(6, 6), fontsize=8, color="#7f3000")
    for k, ob in enumerate(obstacles):
        p0, p1, r = ob.footprint()
        label = "obstacle" if k == 0 else None
        if ob.moves:  # the sweep: a thick line as wide as the body, and the body where it starts
            ax.plot([p0[0], p1[0]], [p0[1], p1[1]], color="#7f8c8d", lw=2, ls=":", zorder=2)
            ax.add_patch(plt.Circle(tuple(ob.position(0.0)[:2]), r, color="#7f8c8d", alpha=0.8, zorder=2, label=label))
        elif ob.shape == "pillar":
            ax.add_patch(plt.Circle(tuple(p0), r, color="#7f8c8d", alpha=0.8, zorder=2, label=label))
        else:
            hx, hy = ob.half_extents[:2]
            c, s = np.cos(ob.yaw), np.sin(ob.yaw)
            corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]) @ np.array([[c, s], [-s, c]]) + ob.centre[:2]
            ax.add_patch(plt.Polygon(corners, color="#7f8c8d", alpha=0.8, zorder=2, label=label))
    sx, sy = track.start[:2]
    ax.plot(sx, sy, marker="s", color="black", zorder=4, label="start")
    for k, path in enumerate(paths):
        label = labels[k] if labels else ("drone" if k == 0 else None)
        ax.plot(path[:, 0], path[:, 1], color="#c0392b", lw=1.2, alpha=0.8, zorder=2, label=label)
    for k, path in enumerate(rival_paths):
        ok = np.isfinite(path).all(axis=1) & (np.abs(path[:, 0]) < 500)
        if ok.any():
            ax.plot(path[ok, 0], path[ok, 1], color="#2e86c1", lw=1.0, ls="--", alpha=0.7, zorder=2,
                    label="rival" if k == 0 else None)
    ax.set_aspect("equal")
    ax.set_xlim(-fx / 2 - 2, fx / 2 + 2)
    ax.set_ylim(-fy / 2 - 2, fy / 2 + 2)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{track.name}: top-down view")
    ax.legend(loc="upper right", fontsize=8)
    return save_figure(fig, out)


LABEL_COLOURS = {-1: "#bbbbbb", 0: "#7f8c8d", 1: "#d35400", 2: "#2e86c1"}
LABEL_NAMES = {0: "background", 1: "gate", 2: "drone"}


def plot_scan(points: np.ndarray, labels: np.ndarray, out: str | Path, title: str = "LiDAR scan (body frame)") -> Path:
    """Save a PNG of one scan from above (x forward, y left) and from the side, coloured by label."""
    hit = labels >= 0
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), dpi=110, gridspec_kw={"width_ratios": [1.3, 1]})
    for ax, (i, j, xl, yl) in zip(axes, [(0, 1, "x forward (m)", "y left (m)"), (0, 2, "x forward (m)", "z up (m)")]):
        for label, name in LABEL_NAMES.items():
            sel = hit & (labels == label)
            ax.scatter(points[sel, i], points[sel, j], s=4 if label == 0 else 9, c=LABEL_COLOURS[label],
                       label=f"{name} ({int(sel.sum())})")
        ax.scatter([0], [0], marker="^", c="black", s=40, label="sensor")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    axes[0].set_aspect("equal")
    axes[0].legend(fontsize=8, loc="upper left")
    fig.suptitle(title)
    return save_figure(fig, out)
