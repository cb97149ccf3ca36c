"""Side by side comparison of training runs: their learning curves on one figure and a results table.

A run is a ``uav-train`` folder (``metrics.csv``, and ``warm_start.json`` when it imitated first); its
evaluation is a ``uav-eval`` ``eval.json``. Frames on the x axis are all the env frames a run used,
imitation included, so arms with and without a warm start are compared at the same budget.
"""

from __future__ import annotations

import csv
import json
import math
import statistics
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..algo.intervals import wilson_interval  # noqa: E402
from ..algo.metrics import current_names  # noqa: E402
from ..files.figures import save_figure  # noqa: E402

__all__ = ["Arm", "load_arm", "plot_comparison", "results_table", "seeds_table"]


@dataclass
class Arm:
    """One arm of a comparison: its label, the periodic-evaluation rows of its run, and its evaluation.

    ``rows`` are the ``metrics.csv`` rows that hold an evaluation, with ``frames`` shifted by the run's
    imitation frames (``imitation_frames``); ``evaluation`` is the parsed ``eval.json`` or ``None``.
    """

    label: str
    rows: list[dict]
    imitation_frames: int
    evaluation: dict | None


def _float(v: str) -> float:
    return float(v) if v not in ("", None) else math.nan


def load_arm(label: str, run_dir: str | Path, eval_json: str | Path | None = None,
             max_frames: int | None = None) -> Arm:
    """Read a run folder (and optionally its ``eval.json``); a clear error names what is missing.

    ``max_frames`` keeps the evaluations up to that many env frames (imitation included): a longer run
    read at the budget of the others.
    """
    run_dir = Path(run_dir)
    metrics = run_dir / "metrics.csv"
    if not metrics.is_file():
        raise FileNotFoundError(f"arm {label!r}: {metrics} does not exist (expected a uav-train run folder)")
    imitation = 0
    warm = run_dir / "warm_start.json"
    if warm.is_file():
        rounds = json.loads(warm.read_text()).get("rounds", [])
        imitation = int(rounds[-1]["frames"]) if rounds else 0
    with metrics.open() as f:
        rows = [current_names({k: _float(v) for k, v in r.items()}) for r in csv.DictReader(f)]
    rows = [dict(r, frames=r["frames"] + imitation) for r in rows if math.isfinite(r.get("eval/completion_rate", math.nan))]
    if max_frames is not None:
        rows = [r for r in rows if r["frames"] <= max_frames]
    evaluation = None
    if eval_json is not None:
        eval_json = Path(eval_json)
        if eval_json.is_dir():
            eval_json = eval_json / "eval.json"
        if not eval_json.is_file():
            raise FileNotFoundError(f"arm {label!r}: {eval_json} does not exist (expected a uav-eval eval.json)")
        evaluation = json.loads(eval_json.read_text())
    return Arm(label, rows, imitation, evaluation)


def plot_comparison(arms: list[Arm], out: str | Path, title: str = "") -> Path:
    """Save a PNG: lap completion, gates per episode and median lap time of each arm's periodic evaluation
    vs env frames; where arms have an ``eval.json``, a fourth panel: each label's laps over all its
    evaluated episodes with the Wilson 95% interval, its seeds as dots."""
    evaluated = any(a.evaluation for a in arms)
    fig, axes = plt.subplots(1, 4 if evaluated else 3, figsize=(21 if evaluated else 16, 4.2), dpi=110)
    colours = {}  # arms sharing a label (seeds of one arm) share a colour and one legend entry
    for arm in arms:
        x = [r["frames"] for r in arm.rows]
        first = arm.label not in colours
        style = {"label": arm.label if first else None, "color": colours.get(arm.label)}
        line = axes[0].plot(x, [r["eval/completion_rate"] for r in arm.rows], "o-", ms=3, **style)[0]
        colours.setdefault(arm.label, line.get_color())
        axes[1].plot(x, [r["eval/gates_passed_mean"] for r in arm.rows], "o-", ms=3, color=line.get_color())
        axes[2].plot(x, [r.get("eval/lap_time_median_s", math.nan) for r in arm.rows], "o-", ms=3, color=line.get_color())
        if arm.imitation_frames:
            for ax in axes[:3]:
                ax.axvline(arm.imitation_frames, color=line.get_color(), lw=0.6, ls=":")
    axes[0].set_ylim(-0.05, 1.05)
    axes[0].set_ylabel("lap completion (deterministic evaluation)")
    axes[1].set_ylim(-0.3, 12.5)
    axes[1].set_ylabel("gates passed per episode (evaluation)")
    axes[2].set_ylabel("median lap time of the completed laps (s)")
    for ax in axes[:3]:
        ax.set_xlabel("env frames (imitation + PPO; dotted: end of imitation)")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v / 1000:.0f}k"))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    if evaluated:
        _plot_evaluations(axes[3], arms, colours)
    fig.suptitle(title)
    return save_figure(fig, out)


def _by_label(arms: list[Arm]) -> dict[str, list[Arm]]:
    groups: dict[str, list[Arm]] = {}
    for arm in arms:
        groups.setdefault(arm.label, []).append(arm)
    return groups


def _laps(evaluations: list[dict]) -> tuple[int, int]:
    """(laps, episodes) over the evaluations."""
    return (sum(round(e["completion_rate"] * e["episodes"]) for e in evaluations),
            sum(e["episodes"] for e in evaluations))


def _plot_evaluations(ax, arms: list[Arm], colours: dict) -> None:
    evaluated = {label: [a.evaluation for a in group if a.evaluation] for label, group in _by_label(arms).items()}
    labels = [label for label, evals in evaluated.items() if evals]
    for i, label in enumerate(labels):
        evals = evaluated[label]
        laps, n = _laps(evals)
        lo, hi = wilson_interval(laps, n)
        ax.bar(i, laps / n, color=colours.get(label), alpha=0.6)
        ax.errorbar(i, laps / n, yerr=[[laps / n - lo], [hi - laps / n]], color="black", capsize=4)
        ax.plot([i] * len(evals), [e["completion_rate"] for e in evals], "ko", ms=4)
    ax.set_xticks(range(len(labels)), [label.replace(" ", "\n", 1) for label in labels], fontsize=8)
    ax.set_xlim(-0.6, len(labels) - 0.4)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("evaluated laps (all seeds, Wilson 95%; dots: seeds)")
    ax.grid(alpha=0.3, axis="y")


def _cell(v, fmt: str = "{:.2f}") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return fmt.format(v)


def _score(row: dict) -> float:
    """The ``best.pt`` rule (``algo.rollout_stats.eval_score``) on a metrics row."""
    from ..algo.rollout_stats import eval_score  # noqa: PLC0415 - the one definition of the rule

    return eval_score({"completion_rate": row["eval/completion_rate"], "gates_passed_mean": row["eval/gates_passed_mean"],
                       "lap_time_median_s": row.get("eval/lap_time_median_s", math.nan)})


def results_table(arms: list[Arm]) -> str:
    """A Markdown table: budget, best periodic evaluation and, where given, the final evaluation's race metrics."""
    head = ("| arm | env frames at the last evaluation | best periodic eval (completion @ frames, the best.pt rule) | eval episodes | laps | "
            "gate hits | rival hits | ground hits | obstacle hits | median lap (s) | rival lap (s) | ratio |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for arm in arms:
        frames = int(max((r["frames"] for r in arm.rows), default=arm.imitation_frames))
        best = max(arm.rows, key=_score, default=None)
        best_cell = "-" if best is None else f"{best['eval/completion_rate']:.0%} @ {int(best['frames']):,}"
        e = arm.evaluation or {}
        n = e.get("episodes")
        causes = e.get("collisions_by_cause", {})

        def rate(count):
            return "-" if n is None or count is None else f"{count / n:.0%}"

        lines.append("| " + " | ".join([
            arm.label,
            f"{frames:,}",
            best_cell,
            _cell(n, "{}"),
            "-" if n is None else f"{e['completion_rate']:.0%}",
            rate(causes.get("gate")),
            rate(causes.get("drone")),
            rate(causes.get("ground")),
            rate(causes.get("obstacle", 0)),
            _cell(e.get("lap_time_median_s")),
            _cell(e.get("baseline_lap_time_median_s")),
            _cell(e.get("lap_time_ratio_to_baseline"), "{:.2f}x"),
        ]) + " |")
    return "\n".join(lines) + "\n"


def seeds_table(arms: list[Arm]) -> str:
    """A Markdown table with one row per label: arms that share a label are seeds of one arm.

    Each cell lists the seeds' final evaluations in the order given ("100% / 95% / 100%"), then the
    arm's totals: laps and collisions over all its episodes, the median of the seeds' median laps and
    ratios. Arms without an ``eval.json`` count as "-".
    """
    groups = _by_label(arms)
    head = ("| arm | seeds | laps per seed | all episodes: laps (Wilson 95%) | gate hits | rival hits | obstacle hits | "
            "median lap per seed (s) | ratio per seed | median ratio |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for label, group in groups.items():
        evals = [a.evaluation for a in group]
        done = [e for e in evals if e]
        episodes = sum(e["episodes"] for e in done)

        def total(fn):
            return "-" if not episodes else f"{sum(fn(e) for e in done) / episodes:.0%}"

        def per_seed(fn, fmt):
            return " / ".join("-" if not e else _cell(fn(e), fmt) for e in evals)

        ratios = [e["lap_time_ratio_to_baseline"] for e in done if e.get("lap_time_ratio_to_baseline")]
        laps, _ = _laps(done)
        lo, hi = wilson_interval(laps, episodes) if episodes else (0.0, 0.0)
        lines.append("| " + " | ".join([
            label, str(len(group)),
            per_seed(lambda e: e["completion_rate"] * 100, "{:.0f}%"),
            "-" if not episodes else f"{laps}/{episodes} ({lo:.0%}-{hi:.0%})",
            total(lambda e: e.get("collisions_by_cause", {}).get("gate", 0)),
            total(lambda e: e.get("collisions_by_cause", {}).get("drone", 0)),
            total(lambda e: e.get("collisions_by_cause", {}).get("obstacle", 0)),
            per_seed(lambda e: e.get("lap_time_median_s"), "{:.2f}"),
            per_seed(lambda e: e.get("lap_time_ratio_to_baseline"), "{:.2f}x"),
            _cell(statistics.median(ratios) if ratios else None, "{:.2f}x"),
        ]) + " |")
    return "\n".join(lines) + "\n"
