"""uav-compare: runs written by the trainer's own MetricsLogger, compared on one figure and one table."""

import json

import pytest

from uav_torchrl.cli.compare import main, parse_arm
from uav_torchrl.algo.metrics import MetricsLogger


def _run(path, evals, imitation=None, legacy=False):
    """A run folder as uav-train writes it: a training row every batch, an evaluation row now and then
    (``legacy``: with the evaluation's column names of runs made before they were eval.json's)."""
    log = MetricsLogger(path)
    gates_key, lap_key = ("eval/gates", "eval/lap_time_s") if legacy else ("eval/gates_passed_mean", "eval/lap_time_median_s")
    for frames, ev in evals:
        log.log(frames, {"train/gates": 5.0})
        if ev is not None:
            completion, gates, lap = ev
            log.log(frames, {"eval/completion_rate": completion, gates_key: gates, lap_key: lap, "train/gates": 5.0})
    if imitation is not None:
        (path / "warm_start.json").write_text(json.dumps({"rounds": [{"frames": imitation // 2},
                                                                     {"frames": imitation}]}))
    return path


def test_compare_shifts_imitated_runs_by_their_frames_and_tables_the_evaluation(tmp_path, capsys):
    a = _run(tmp_path / "a", [(0, (1.0, 12.0, 11.0)), (4096, None), (8192, (1.0, 12.0, 10.0))], imitation=30000)
    b = _run(tmp_path / "b", [(0, (0.0, 0.0, float("nan"))), (8192, (0.5, 7.0, 14.0))], legacy=True)  # an older run
    (tmp_path / "eval").mkdir()
    (tmp_path / "eval" / "eval.json").write_text(json.dumps({
        "episodes": 20, "completion_rate": 0.95, "collisions_by_cause": {"gate": 1, "drone": 0, "ground": 0},
        "lap_time_median_s": 10.0, "baseline_lap_time_median_s": 16.0, "lap_time_ratio_to_baseline": 0.625}))
    fig, table = tmp_path / "cmp.png", tmp_path / "cmp.md"
    assert main([f"imitated={a}:{tmp_path / 'eval'}", f"scratch={b}", "--out", str(fig), "--table", str(table)]) == 0
    text = table.read_text()
    rows = {line.split("|")[1].strip(): line for line in text.splitlines()[2:]}
    # the imitated run's budget counts its 30k imitation frames; best.pt's rule picks the faster full lap
    assert "| 38,192 | 100% @ 38,192 | 20 | 95% | 5% | 0% | 0% | 0% | 10.00 | 16.00 | 0.62x |" in rows["imitated"]
    assert "| 8,192 | 50% @ 8,192 | - |" in rows["scratch"]
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "imitated" in capsys.readouterr().out


@pytest.mark.parametrize("arm", ["no-label", "=dir", "label="])
def test_parse_arm_refuses_what_is_not_label_equals_run(arm):
    with pytest.raises(ValueError, match="LABEL=RUN_DIR"):
        parse_arm(arm)


def test_missing_run_folder_is_named(tmp_path, capsys):
    assert main([f"x={tmp_path / 'nowhere'}", "--out", str(tmp_path / "f.png")]) == 2
    err = capsys.readouterr().err
    assert "nowhere" in err and "metrics.csv" in err
    assert not (tmp_path / "f.png").exists()


def test_max_frames_reads_a_longer_run_at_the_budget_of_the_others(tmp_path, capsys):
    long = _run(tmp_path / "long", [(0, (1.0, 12.0, 11.0)), (8192, (0.0, 3.0, float("nan"))),
                                    (16384, (1.0, 12.0, 9.0))], imitation=1000)
    assert main([f"long={long}", "--out", str(tmp_path / "f.png"), "--max-frames", "9192"]) == 0
    row = capsys.readouterr().out.splitlines()[2]
    assert "| 9,192 | 100% @ 1,000 |" in row  # the 16,384-frame evaluation is past the budget
    assert main([f"long={long}", "--out", str(tmp_path / "f.png"), "--max-frames", "0"]) == 2
    assert "--max-frames must be a positive" in capsys.readouterr().err


def test_runs_under_one_label_are_seeds_of_one_arm(tmp_path, capsys):
    def evaluation(name, laps, gate_hits, lap, ratio):
        (tmp_path / name).mkdir()
        (tmp_path / name / "eval.json").write_text(json.dumps({
            "episodes": 20, "completion_rate": laps / 20, "collisions_by_cause": {"gate": gate_hits, "drone": 0, "ground": 0},
            "lap_time_median_s": lap, "baseline_lap_time_median_s": 16.0, "lap_time_ratio_to_baseline": ratio}))
        return tmp_path / name

    runs = [_run(tmp_path / f"r{i}", [(0, (1.0, 12.0, 11.0))]) for i in range(3)]
    evals = [evaluation("e0", 20, 0, 10.0, 0.62), evaluation("e1", 18, 2, 11.0, 0.69), evaluation("e2", 20, 0, 10.5, 0.66)]
    arms = [f"mlp={runs[0]}:{evals[0]}", f"mlp={runs[1]}:{evals[1]}", f"mlp={runs[2]}:{evals[2]}", f"other={runs[0]}"]
    assert main([*arms, "--out", str(tmp_path / "f.png"), "--table", str(tmp_path / "t.md")]) == 0
    seeds = {line.split("|")[1].strip(): line for line in (tmp_path / "t.md").read_text().split("\n\n")[1].splitlines()[2:]}
    assert "| mlp | 3 | 100% / 90% / 100% | 58/60 (89%-99%) | 3% | 0% | 0% | 10.00 / 11.00 / 10.50 | 0.62x / 0.69x / 0.66x | 0.66x |" in seeds["mlp"]
    assert "| other | 1 | - | - |" in seeds["other"]


def test_a_resumed_older_run_keeps_its_rows_under_the_evaluations_current_names(tmp_path):
    old = _run(tmp_path / "old", [(0, (1.0, 12.0, 11.0))], legacy=True)
    log = MetricsLogger(old)  # what a resume into that folder does
    log.log(4096, {"eval/completion_rate": 1.0, "eval/gates_passed_mean": 12.0, "eval/lap_time_median_s": 10.5})
    header = (old / "metrics.csv").read_text().splitlines()[0].split(",")
    assert "eval/gates_passed_mean" in header and "eval/gates" not in header and "eval/lap_time_s" not in header
    assert [r["eval/lap_time_median_s"] for r in log.rows if r.get("eval/completion_rate") == 1.0] == [11.0, 10.5]
