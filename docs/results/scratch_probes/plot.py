"""probes.png: gates passed per training episode (and per evaluation episode) against frames, one line
per probe of docs/scratch.md.  ``.venv/bin/python docs/results/scratch_probes/plot.py``"""

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).parent


def column(rows, key):
    return [(int(r["frames"]), float(r[key])) for r in rows if r.get(key) not in (None, "")]


fig, (train, evaluation) = plt.subplots(1, 2, figsize=(13, 4.8), sharex=True)
for folder in sorted(p for p in HERE.iterdir() if (p / "metrics.csv").is_file()):
    rows = list(csv.DictReader((folder / "metrics.csv").open()))
    points = column(rows, "train/gates")
    smooth = [(f, sum(g for _, g in points[max(0, i - 4):i + 1]) / len(points[max(0, i - 4):i + 1]))
              for i, (f, _) in enumerate(points)]
    line, = train.plot(*zip(*smooth), label=folder.name.replace("_", " ", 1))
    evals = column(rows, "eval/gates")
    if evals:
        evaluation.plot(*zip(*evals), "o-", color=line.get_color(), label=folder.name.replace("_", " ", 1))
train.set(title="training episodes (gates x1, x1.5, x2 from probe 5 on; mean of 5 batches)",
          xlabel="frames", ylabel="gates passed per episode")
evaluation.set(title="periodic evaluation: nominal gates, from the start (take-off)", xlabel="frames",
               ylabel="gates passed per episode")
train.legend(fontsize=8)
evaluation.legend(fontsize=8)
for ax in (train, evaluation):
    ax.grid(alpha=0.3)
fig.tight_layout()
fig.savefig(HERE / "probes.png", dpi=110)
