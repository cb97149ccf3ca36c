"""kill -9 of ``uav-train`` at moments spread over its phases, then the checks a user relies on after a crash.

    python -m tests.fault_injection --kills 20 --out docs/results/fault_injection

Each kill starts a small real training run (state-only policy on a 2-gate track, 2 multi_sync workers x 4
races, a 2-round warm start, evaluations and checkpoints every 2 batches) in its own folder and process
group, waits until the run's ``status.json`` shows the target phase (warm_start, collect, update,
checkpoint, evaluate in turn), kills the run with SIGKILL, and checks:

- no process of the run's group is left after 60 s (the workers die with their parent: at once, or,
  for one spawned in the last seconds before the kill, as soon as its imports finish);
- ``checkpoints/last.pt`` loads, and ``metrics.csv`` parses (every row as wide as the header);
- ``resume=last.pt`` into the same folder (the dead run's lock must not block it) runs one more batch,
  or to the end of the run for every fifth kill.

The phase a kill hit is the one ``status.json`` holds after the kill (the file is rewritten atomically at
each phase change, so it names the phase the process died in). Writes ``kills.csv`` and ``table.md``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

DATA = Path(__file__).parent / "data"
TARGETS = ("warm_start", "collect", "update", "checkpoint", "evaluate")
BATCH = 512
TOTAL = 8 * BATCH
# a worker spawned just before the kill first finishes importing (seconds on a busy machine), then sees
# its parent gone and exits: a process still there after this long counts as left running
LEFTOVER_S = 60.0
CONFIG = [
    f"env.track_file={DATA / 'two_gates.yaml'}", "rival=none", "model=mlp", "transforms=none",
    "env.time_limit_s=6", "env.max_distance=15", "logger.tensorboard=false", "train.eval_env=null",
    "collector=multi_sync", "collector.workers=2", "collector.envs_per_worker=4",
    f"collector.frames_per_batch={BATCH}", "algo.minibatch_size=256", "algo.epochs=2",
    "algo.warm_start.frames=2000", "algo.warm_start.rounds=2", "algo.warm_start.epochs=3",
    "algo.warm_start.critic_batches=1", f"train.eval_every_frames={2 * BATCH}", "train.eval_episodes=4",
    f"train.checkpoint_every_frames={2 * BATCH}",
]


def train_cmd(run: Path, total: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "uav_torchrl.cli.train", *CONFIG, f"collector.total_frames={total}",
            f"hydra.run.dir={run}", *extra]


def status(run: Path) -> dict:
    try:
        return json.loads((run / "status.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def group_alive(pgid: int) -> list[int]:
    alive = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                alive.append(int(entry.name))
    return alive


def metrics_parse(path: Path) -> int:
    """Rows of ``metrics.csv`` (0 if absent); raises if a row is torn or not numeric."""
    if not path.is_file():
        return 0
    rows = list(csv.reader(path.open()))
    header, body = rows[0], rows[1:]
    for row in body:
        if len(row) != len(header):
            raise ValueError(f"torn row in {path}: {row}")
        [float(v) for v in row if v != ""]
    return len(body)


def kill_once(run: Path, target: str, rng: random.Random, timeout: float = 240.0) -> dict:
    """Start a run, SIGKILL it in ``target``, check what it left, resume it; one result row."""
    ckpt = run / "checkpoints" / "last.pt"
    proc = subprocess.Popen(train_cmd(run, TOTAL), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True, text=True)
    start, visits, previous = time.monotonic(), 0, ""
    visit = 1 if target == "warm_start" else rng.randint(1, 3)  # which visit of the phase the kill lands in
    try:
        while True:
            if proc.poll() is not None:
                return {"target": target, "hit": "run ended first", "ok": False, "error": proc.stderr.read()[-300:]}
            if time.monotonic() - start > timeout:
                raise TimeoutError(f"{target} not reached in {timeout} s")
            phase = status(run).get("phase", "")
            if phase == target and previous != target and ckpt.is_file():  # a checkpoint exists to go back to
                visits += 1
                if visits >= visit:
                    if target in ("warm_start", "collect"):  # long phases: somewhere inside
                        time.sleep(rng.uniform(0.0, 0.5))
                    os.kill(proc.pid, signal.SIGKILL)
                    break
            previous = phase
            time.sleep(0.0005)
    finally:
        proc.wait()
    killed_at = time.monotonic()
    hit = status(run)
    leftover = group_alive(proc.pid)
    while leftover and time.monotonic() - killed_at < LEFTOVER_S:
        time.sleep(0.2)
        leftover = group_alive(proc.pid)
    row = {"target": target, "hit": hit.get("phase", "?"), "frames_at_kill": hit.get("frames", 0),
           "leftover_processes": len(leftover), "group_gone_s": round(time.monotonic() - killed_at, 1)}
    for pid in leftover:  # do not let one failure spoil the next kills
        os.kill(pid, signal.SIGKILL)

    from uav_torchrl.algo.checkpoint import load_checkpoint

    state = load_checkpoint(ckpt)
    row["last_pt_frames"] = state["frames"]
    row["last_pt_warm_rounds"] = state["extra"].get("warm_start_rounds", "")
    row["metrics_rows"] = metrics_parse(run / "metrics.csv")
    row["tmp_files_left"] = len(list((run / "checkpoints").glob(".*.tmp")))
    return row


def resume(run: Path, row: dict, to_end: bool) -> dict:
    total = TOTAL if to_end else max(row["last_pt_frames"] + BATCH, BATCH)
    t = time.monotonic()
    proc = subprocess.run(train_cmd(run, total, f"resume={run / 'checkpoints' / 'last.pt'}"), capture_output=True,
                          text=True, timeout=900)
    summary = json.loads((run / "summary.json").read_text()) if proc.returncode == 0 else {}
    return {"resume_to": total, "resume_rc": proc.returncode, "resumed_frames": summary.get("frames", ""),
            "resume_s": round(time.monotonic() - t, 1),
            "resume_error": "" if proc.returncode == 0 else proc.stderr.strip().splitlines()[-1][:200]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--out", type=Path, default=Path("runs/fault_injection"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--targets", nargs="+", choices=TARGETS, default=list(TARGETS),
                        help="the phases to kill in, in turn (default: all five)")
    args = parser.parse_args()
    if args.kills < 1:
        parser.error(f"--kills must be >= 1, got {args.kills}")
    args.out.mkdir(parents=True, exist_ok=True)
    rng = random.Random(args.seed)
    rows = []
    for k in range(args.kills):
        run = args.out / "runs" / f"kill_{k:02d}"
        if run.exists():
            import shutil

            shutil.rmtree(run)
        target = args.targets[k % len(args.targets)]
        row = {"kill": k, **kill_once(run, target, rng)}
        if "last_pt_frames" in row:
            row.update(resume(run, row, to_end=k % 5 == 4))
            row["ok"] = (row["leftover_processes"] == 0 and row["resume_rc"] == 0
                         and row["resumed_frames"] == row["resume_to"])
        rows.append(row)
        print(json.dumps(row), flush=True)
    keys = list(dict.fromkeys(k for r in rows for k in r))
    with (args.out / "kills.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, keys)
        writer.writeheader()
        writer.writerows(rows)
    hits = {p: sum(r["hit"] == p for r in rows) for p in TARGETS if any(r["hit"] == p for r in rows)}
    lines = ["| kill | target | phase hit | frames at kill | last.pt (frames, warm rounds) | metrics rows | "
             "group gone after | left processes | resumed to | ok |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['kill']} | {r['target']} | {r['hit']} | {r.get('frames_at_kill', '')} | "
                     f"{r.get('last_pt_frames', '-')}, {r.get('last_pt_warm_rounds', '') or '-'} | "
                     f"{r.get('metrics_rows', '-')} | {r.get('group_gone_s', '-')} s | {r.get('leftover_processes', '-')} | "
                     f"{r.get('resumed_frames', '-')} of {r.get('resume_to', '-')} | {'yes' if r.get('ok') else 'NO'} |")
    lines.append("")
    lines.append(f"Phases hit: {hits}; {sum(bool(r.get('ok')) for r in rows)} of {len(rows)} kills passed every check.")
    (args.out / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    sys.exit(0 if all(r.get("ok") for r in rows) else 1)


if __name__ == "__main__":
    main()
