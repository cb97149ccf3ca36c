"""``uav-replay``: summarise a recorded episode and draw it (top-down PNG, optional video).

    uav-replay path=runs/2026-12-13/12-00-00-eval/episodes/ep_0.mcap
    uav-replay path=.../ep_0.mcap video=true          # replay.mp4 with ffmpeg, else replay.gif
    uav-replay path=.../ep_0.mcap.part recover=true   # a file cut short by a hard kill: what is intact

Prints the duration, the topics with their message counts, gates passed, return, lap time and crash
cause; writes ``replay_topdown.png`` (and the video) into the run folder or ``out``.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from ..recording.mcap_reader import read_episode
from ..analysis.plots import plot_topdown
from ..sim.obstacles import obstacle_from_dict
from ..sim.track import track_from_dict
from .app import CONFIG_PATH, clean_errors, run_dir
from .replay_schema import ReplayConfig, register
from .schema import validate

register()


def _fmt(v) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def summarize_episode(ep: dict) -> dict:
    """Duration, counts and race outcome of a ``read_episode`` dict (the summary topic when present)."""
    steps = ep.get("/rl/step", {})
    final = ep.get("/rl/episode", {})
    t = steps.get("t", np.zeros(0))
    out = {
        "file": ep["path"],
        "complete": ep["complete"],
        "duration_s": float(t[-1]) if len(t) else 0.0,
        "steps": int(len(t)),
        "gates_passed": final.get("gates_passed", int(steps["gates_passed"][-1]) if len(t) else 0),
        "return": final.get("return", float(steps["reward"].sum()) if len(t) else 0.0),
        "lap_time_s": final.get("lap_time_s"),
        "crash_cause": final.get("crash_cause") or "-",
        "interrupted": final.get("interrupted", "-"),
        "seed": ep["metadata"].get("episode", {}).get("seed", "-"),
        "checkpoint": ep["metadata"].get("episode", {}).get("checkpoint", "-"),
    }
    return out


def format_episode(summary: dict, topics: dict) -> str:
    lines = [f"{k:>14}: {_fmt(v)}" for k, v in summary.items()]
    lines.append(f"{'topics':>14}:")
    lines += [f"{'':>16}{topic:<22}{count:>7}" for topic, count in sorted(topics.items())]
    return "\n".join(lines)


def _rotation(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def write_video(ep: dict, track, out_dir: Path, fps: int, max_frames: int) -> Path:
    """A top-down animation (drone, rival, LiDAR hits in the world frame): mp4 if ffmpeg exists, else GIF."""
    import matplotlib.pyplot as plt
    from matplotlib import animation

    pose, cloud = ep["/drone/pose"], ep.get("/lidar/raw")
    rival = ep.get("/rival/pose")
    n = len(pose["t"])
    frames = np.unique(np.linspace(0, n - 1, min(n, max_frames)).astype(int))
    fig, ax = plt.subplots(figsize=(7, 4.6), dpi=80)
    centres = track.centres
    ax.scatter(centres[:, 0], centres[:, 1], marker="s", c="#d35400", s=18, label="gates")
    pts_art = ax.scatter([], [], s=2, c="#7f8c8d", label="LiDAR hits")
    (trail,) = ax.plot([], [], color="#c0392b", lw=1.2, label="drone")
    (dot,) = ax.plot([], [], "o", color="#c0392b")
    (rdot,) = ax.plot([], [], "o", color="#2e86c1", label="rival" if rival else None)
    ax.set_aspect("equal")
    ax.set_xlim(-55, 55)
    ax.set_ylim(-36, 36)
    ax.legend(loc="upper right", fontsize=7)

    def draw(k):
        p, q = pose["position"][k], pose["orientation"][k]
        trail.set_data(pose["position"][: k + 1, 0], pose["position"][: k + 1, 1])
        dot.set_data([p[0]], [p[1]])
        if cloud is not None and k < len(cloud["points"]):
            world = cloud["points"][k] @ _rotation(q).T + p
            pts_art.set_offsets(world[:, :2] if len(world) else np.zeros((0, 2)))
        if rival is not None and k < len(rival["t"]):
            rdot.set_data([rival["position"][k, 0]], [rival["position"][k, 1]])
        ax.set_title(f"t = {pose['t'][k]:.2f} s")
        return trail, dot, pts_art, rdot

    anim = animation.FuncAnimation(fig, draw, frames=frames, blit=False)
    if shutil.which("ffmpeg") and animation.writers.is_available("ffmpeg"):
        path = out_dir / "replay.mp4"
        anim.save(path, writer=animation.FFMpegWriter(fps=fps))
    else:
        path = out_dir / "replay.gif"
        anim.save(path, writer=animation.PillowWriter(fps=fps))
    plt.close(fig)
    return path


def replay(cfg: ReplayConfig, out_dir: Path) -> dict:
    """Read ``cfg.path``, print nothing, write the PNG (and video); returns the summary with the paths."""
    ep = read_episode(cfg.path, recover=cfg.recover)
    summary = summarize_episode(ep)
    if ep["track"] is None or "/drone/pose" not in ep:
        raise ValueError(f"{cfg.path}: no track (metadata or /gates) or no /drone/pose messages to draw")
    track = track_from_dict(ep["track"], source=f"{cfg.path} track")
    out_dir.mkdir(parents=True, exist_ok=True)
    rival = [ep["/rival/pose"]["position"]] if "/rival/pose" in ep else []
    lap = summary["lap_time_s"]
    title = f"{track.name}: {Path(cfg.path).name}, {summary['gates_passed']} gates" + (f", lap {lap:.2f} s" if lap else "")
    obstacles = [obstacle_from_dict(o) for o in ep["obstacles"]]
    summary["png"] = str(plot_topdown(track, [ep["/drone/pose"]["position"]], out_dir / "replay_topdown.png", rival,
                                      title=title, obstacles=obstacles))
    if cfg.video:
        summary["video"] = str(write_video(ep, track, out_dir, cfg.video_fps, cfg.video_max_frames))
    summary["topics"] = ep["topics"]
    return summary


@hydra.main(version_base=None, config_path=CONFIG_PATH, config_name="replay")
@clean_errors
def main(cfg: DictConfig) -> None:
    if OmegaConf.is_missing(cfg, "path"):
        raise ValueError("path=EPISODE.mcap is required (a file from uav-eval record=true: <run>/episodes/ep_<n>.mcap)")
    params = validate(cfg, ReplayConfig)
    out = Path(params.out) if params.out else run_dir()
    summary = replay(params, out)
    topics = summary.pop("topics")
    print(format_episode(summary, topics))


if __name__ == "__main__":
    main()
