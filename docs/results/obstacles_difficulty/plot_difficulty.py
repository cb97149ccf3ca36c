"""Results per difficulty (issue 18): laps without collision with their Wilson 95% intervals against the
obstacle knobs, from the ``eval_<name>.json`` files beside this script (``uav-eval ... episodes=50``;
``eval_mixed-dynamic-count4.json`` is the same evaluation as ``eval_mixed-dynamic-speed4.json``: count 4 at
max_speed 4 are both knobs' defaults).

    python docs/results/obstacles_difficulty/plot_difficulty.py    # writes difficulty.png, prints the table
"""
import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

HERE = Path(__file__).parent
PANELS = [  # (file name pattern, x label, title)
    (r"eval_static-count(\d+)\.json", "obstacles.count (static)",
     "shipped ppo_pointnet_obstacles.pt (trained on 4 static)"),
    (r"eval_mixed-dynamic-count(\d+)\.json", "obstacles.count (dynamic, max_speed 4)",
     "mixed recipe seed 0 (trained on 4 mixed)"),
    (r"eval_mixed-dynamic-speed(\d+)\.json", "obstacles.max_speed m/s (dynamic, count 4)",
     "mixed recipe seed 0 (trained at max_speed 4)"),
]


def rows(pattern: str) -> list[tuple[int, dict]]:
    found = [(int(m.group(1)), json.loads(p.read_text())) for p in HERE.iterdir() if (m := re.fullmatch(pattern, p.name))]
    return sorted(found, key=lambda r: r[0])


def main() -> None:
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4.2 * len(PANELS), 3.6), sharey=True)
    print("| policy | knob | value | laps (Wilson 95%) | collisions (obstacle / gate) | median lap / the rival's |")
    print("|---|---|---|---|---|---|")
    for ax, (pattern, xlabel, title) in zip(axes, PANELS):
        data = rows(pattern)
        if not data:
            continue
        xs = [x for x, _ in data]
        rate = [100 * d["completion_rate"] for _, d in data]
        lo = [100 * (d["completion_rate"] - d["completion_rate_ci95"][0]) for _, d in data]
        hi = [100 * (d["completion_rate_ci95"][1] - d["completion_rate"]) for _, d in data]
        ax.errorbar(xs, rate, yerr=[lo, hi], marker="o", capsize=3)
        ax.axhline(90, color="grey", ls="--", lw=0.8)
        ax.set_xlabel(xlabel)
        ax.set_title(title, fontsize=9)
        ax.set_xticks(xs)
        ax.set_ylim(0, 102)
        for x, d in data:
            c = d["collisions_by_cause"]
            laps = round(d["completion_rate"] * d["episodes"])
            ci = d["completion_rate_ci95"]
            lap = d.get("lap_time_median_s")
            rival = d.get("baseline_lap_time_median_s")
            lap_txt = f"{lap:.2f} / {rival:.2f} s" if lap and rival else "-"
            print(f"| {title.split(' (')[0]} | {xlabel.split(' (')[0]} | {x} | {laps}/{d['episodes']} "
                  f"({100 * ci[0]:.1f}-{100 * ci[1]:.1f}%) | {c['obstacle']} / {c['gate']} | {lap_txt} |")
    axes[0].set_ylabel("laps without collision (%)")
    fig.tight_layout()
    fig.savefig(HERE / "difficulty.png", dpi=110)


if __name__ == "__main__":
    main()
