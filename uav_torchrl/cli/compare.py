"""``uav-compare``: learning curves of several runs on one figure, and their results table.

    uav-compare "full chain=runs/a" "state-only MLP=runs/b:runs/b-eval" --out ablation.png --table ablation.md

Each arm is ``LABEL=RUN_DIR`` or ``LABEL=RUN_DIR:EVAL`` (a ``uav-eval`` folder or its ``eval.json``). Runs
given under the same LABEL are seeds of one arm: one colour in the figure, and a second table with one
row per arm (each seed's result and the totals). It reads files only, so it takes plain arguments rather
than a Hydra config.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..analysis.compare import load_arm, plot_comparison, results_table, seeds_table


def parse_arm(text: str) -> tuple[str, str, str | None]:
    """``"LABEL=RUN[:EVAL]"`` -> (label, run, eval or None); a clear error for anything else."""
    label, sep, rest = text.partition("=")
    if not sep or not label.strip() or not rest.strip():
        raise ValueError(f"arm {text!r} is not LABEL=RUN_DIR or LABEL=RUN_DIR:EVAL")
    run, _, evaluation = rest.partition(":")
    return label.strip(), run, evaluation or None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="uav-compare", description=__doc__.splitlines()[0])
    parser.add_argument("arms", nargs="+", help="LABEL=RUN_DIR or LABEL=RUN_DIR:EVAL")
    parser.add_argument("--out", type=Path, default=Path("comparison.png"), help="figure (PNG)")
    parser.add_argument("--table", type=Path, default=None, help="also write the Markdown table here")
    parser.add_argument("--title", default="", help="figure title")
    parser.add_argument("--max-frames", type=int, default=None,
                        help="read every run up to this many env frames (imitation included): one budget for all")
    args = parser.parse_args(argv)
    try:
        if args.max_frames is not None and args.max_frames <= 0:
            raise ValueError(f"--max-frames must be a positive number of env frames, got {args.max_frames}")
        arms = [load_arm(*parse_arm(a), max_frames=args.max_frames) for a in args.arms]
    except (ValueError, FileNotFoundError) as err:
        print(f"uav-compare: {err}", file=sys.stderr)
        return 2
    table = results_table(arms)
    if len({a.label for a in arms}) < len(arms):  # seeds of the same arm
        table += "\n" + seeds_table(arms)
    print(table)
    if args.table is not None:
        args.table.parent.mkdir(parents=True, exist_ok=True)
        args.table.write_text(table)
    print(f"figure: {plot_comparison(arms, args.out, args.title)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
