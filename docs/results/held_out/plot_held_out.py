"""Laps on the five hand-drawn tracks per policy, from the eval.json files beside this script.

    python docs/results/held_out/plot_held_out.py      # writes docs/results/held_out/held_out_laps.png
"""

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uav_torchrl.algo.intervals import wilson_interval  # noqa: E402

HERE = Path(__file__).parent
TRACKS = ["hairpins", "kidney", "slalom", "stairs", "tight_loop"]
POLICIES = {  # folder: label
    "random_tracks_policy": "track=random, 30k imitation (shipped until 2026-12-21)",
    "wide_generator_30k_seed0": "track=random_wide, 30k, seed 0",
    "wide_generator_90k_seed0": "track=random_wide, 90k, seed 0",
    "wide_generator_90k_seed1": "track=random_wide, 90k, seed 1",
    "wide_generator_90k_seed2": "track=random_wide, 90k, seed 2",
    "wide_generator_90k_seed1_ppo98k": "seed 1 + 98k PPO frames (a probe)",
}


def laps(folder: str, track: str) -> tuple[int, int]:
    ev = json.loads((HERE / folder / track / "eval.json").read_text())
    return round(ev["completion_rate"] * ev["episodes"]), ev["episodes"]


def main() -> None:
    shown = {k: v for k, v in POLICIES.items() if all((HERE / k / t / "eval.json").is_file() for t in TRACKS)}
    fig, ax = plt.subplots(figsize=(10, 5.5))
    width = 0.8 / len(shown)
    for i, (folder, label) in enumerate(shown.items()):
        counts = [laps(folder, t) for t in TRACKS]
        done, total = sum(c for c, _ in counts), sum(n for _, n in counts)
        low, high = wilson_interval(done, total)
        x = np.arange(len(TRACKS)) + (i - (len(shown) - 1) / 2) * width
        ax.bar(x, [c / n for c, n in counts], width, label=f"{label}: {done}/{total} ({low:.0%}-{high:.0%})")
    ax.set_xticks(np.arange(len(TRACKS)), TRACKS)
    ax.set_ylabel("laps (10 episodes a track, rival on)")
    ax.set_ylim(0, 1.05)
    ax.axhline(0.8, color="grey", lw=0.8, ls="--")
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2)
    ax.set_title("Hand-drawn tracks never trained on: laps per track")
    fig.tight_layout()
    fig.savefig(HERE / "held_out_laps.png", dpi=110)
    print(f"wrote {HERE / 'held_out_laps.png'}")


if __name__ == "__main__":
    main()
