"""The hover probe of docs/scratch.md: the scratch preset's first 114,688 frames, with and without the
gate-frame penalty, several seeds each. Reads ``<arm>-s<seed>.csv`` (each run's metrics.csv) beside this
file; writes ``hover.png`` and prints each run's verdict by the rule fixed before the runs:

- *learned*: the training episodes pass >= 0.5 gates on average over the batches from 98,304 to 114,688 frames;
- *hovers*: <= 0.1 there (the crash rate falls to 0 with it); *between* otherwise.

``.venv/bin/python docs/results/scratch_hover/plot.py``
"""

import csv
import re
import statistics
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).parent
ARMS = {"base": ("reward.gate_potential=1 (the preset until 2026-12-21)", "tab:red"),
        "nopot": ("reward.gate_potential=0 (the preset since)", "tab:blue")}
WINDOW = (98304, 114688)


def series(rows, key):
    return [(int(r["frames"]), float(r[key])) for r in rows if r.get(key) not in (None, "")]


def smooth(points, n=3):
    return [(f, statistics.mean(g for _, g in points[max(0, i - n + 1):i + 1])) for i, (f, _) in enumerate(points)]


def verdict(rows) -> tuple[str, float]:
    window = [g for f, g in series(rows, "train/gates") if WINDOW[0] <= f <= WINDOW[1]]
    mean = statistics.mean(window)
    return ("learned" if mean >= 0.5 else "hovers" if mean <= 0.1 else "between"), mean


fig, (gates, crashes) = plt.subplots(1, 2, figsize=(13, 4.8), sharex=True)
counts: dict[str, list[str]] = {arm: [] for arm in ARMS}
for path in sorted(HERE.glob("*-s*.csv")):
    arm, seed = re.fullmatch(r"(\w+)-s(\d+)", path.stem).groups()
    rows = list(csv.DictReader(path.open()))
    label, colour = ARMS[arm]
    kind, mean = verdict(rows)
    counts[arm].append(kind)
    print(f"{arm:6s} seed {seed}: {kind:8s} ({mean:.2f} gates an episode at 98k-115k frames)")
    first = len(counts[arm]) == 1
    gates.plot(*zip(*smooth(series(rows, "train/gates"))), color=colour, alpha=0.8, label=label if first else None)
    crashes.plot(*zip(*smooth(series(rows, "train/crash_rate"))), color=colour, alpha=0.8, label=label if first else None)
for arm, kinds in counts.items():
    print(f"{arm}: " + ", ".join(f"{kinds.count(k)} {k}" for k in ("learned", "between", "hovers")) + f" of {len(kinds)}")
gates.set(title="training episodes (gates x1, x1.5, x2; mid-lap spawns), mean of 3 batches",
          xlabel="frames", ylabel="gates passed per episode")
crashes.set(title="crash rate of the training episodes", xlabel="frames", ylabel="share of episodes ending in a crash")
for ax in (gates, crashes):
    ax.axvspan(*WINDOW, color="grey", alpha=0.15)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(HERE / "hover.png", dpi=110)
