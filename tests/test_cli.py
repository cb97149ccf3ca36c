"""The Hydra entry points run for real: uav-eval with the baseline, bad overrides, configs = code defaults."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from uav_torchrl.algo.config import CollectorParams, PPOParams
from uav_torchrl.cli.train_schema import LoggerParams
from uav_torchrl.envs.config import CONF_DIR, EnvParams
from uav_torchrl.envs.reward import RewardParams
from uav_torchrl.params import to_dict
from uav_torchrl.sim.lidar import LidarParams
from uav_torchrl.sim.rival import RivalParams

from .cli_in_process import eval_in_process, run_main

EVAL_FIELDS = {
    "episodes", "completion_rate", "completion_rate_ci95", "gates_passed_mean", "collision_rate", "lap_time_median_s",
    "baseline_lap_time_median_s", "seed", "checkpoint",
}


def run_cli(module: str, *overrides: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, *overrides], cwd=cwd, capture_output=True, text=True, timeout=300
    )


def test_eval_baseline_completes_a_lap_of_soccer_easy(tmp_path):
    out = tmp_path / "run"
    summary = eval_in_process("checkpoint=baseline", "episodes=1", f"hydra.run.dir={out}")
    assert EVAL_FIELDS <= set(summary)
    assert summary["completion_rate"] == 1.0 and summary["collision_rate"] == 0.0
    assert summary["completion_rate_ci95"] == [pytest.approx(0.2065, abs=1e-3), 1.0]  # 1 of 1: Wilson 21-100%
    assert summary["gates_passed_mean"] == 12
    assert 10 < summary["lap_time_median_s"] < 30
    assert summary["baseline_lap_time_median_s"] == summary["lap_time_median_s"]
    assert (out / "topdown.png").stat().st_size > 10_000


@pytest.mark.slow  # ~22 s: two evaluations; make test-all runs it
def test_baseline_beside_the_rival_collides_at_its_limits_and_laps_when_faster(tmp_path):
    """With the rival on, the planner at the rival's own limits flies into it (they converge on gate 1 side
    by side); at the random-track teacher's 12 m/s / 8 m/s^2 it gets ahead and laps, timed against the rival."""
    summaries = {}
    for speed, accel in ((10, 5), (12, 8)):
        out = tmp_path / f"v{speed}"
        proc = run_cli("uav_torchrl.cli.eval", "checkpoint=baseline", "episodes=1", "plot=false", "baseline.with_rival=true",
                       "baseline.tracking=path", f"baseline.max_speed={speed}", f"baseline.max_accel={accel}",
                       f"hydra.run.dir={out}", cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr[-2000:]
        summaries[speed] = json.loads((out / "eval.json").read_text())
    assert summaries[10]["collisions_by_cause"]["drone"] == 1 and summaries[10]["completion_rate"] == 0.0
    fast = summaries[12]
    assert fast["completion_rate"] == 1.0 and fast["lap_time_median_s"] < fast["baseline_lap_time_median_s"]


def test_bad_overrides_fail_before_any_work(tmp_path):
    from uav_torchrl.cli.eval import main

    bad_value = run_cli("uav_torchrl.cli.eval", "env.spawn=sideways", f"hydra.run.dir={tmp_path / 'a'}", cwd=tmp_path)
    assert bad_value.returncode == 2 and "env.spawn must be one of" in bad_value.stderr  # the real command line once
    table = [  # (override, exit code, what stderr says); the same entry point, run in this process
        ("env.not_a_key=1", 1, "not_a_key"),
        ("episodes=many", 1, "episodes"),
        ("episodes=0", 2, "episodes must be >= 1, got 0"),
        ("num_envs=0", 2, "num_envs must be >= 1, got 0"),
        ("env.track_file=/no/such.yaml", 2, "/no/such.yaml"),
        ("baseline.tracking=sideways", 2, "baseline.tracking must be one of"),
        ("checkpoint=/no/such.pt", 2, "does not exist"),
    ]
    for i, (override, code, message) in enumerate(table):
        got, err = run_main(main, override, f"hydra.run.dir={tmp_path / str(i)}")
        assert got == code and message in err, (override, got, err[-500:])
        assert not (tmp_path / str(i) / "eval.json").exists()
    assert not (tmp_path / "a" / "eval.json").exists()


def test_track_file_override_and_invalid_track_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"name": "x", "start": {"x": 0, "y": 0, "z": 0.1, "yaw_deg": 0}, "gates": []}))
    from uav_torchrl.cli.eval import main

    code, err = run_main(main, f"env.track_file={bad}", f"hydra.run.dir={tmp_path / 'r'}")
    assert code == 2 and "at least 2 gates" in err


def load_group(path: str) -> dict:
    data = yaml.safe_load((CONF_DIR / path).read_text())
    data.pop("defaults", None)
    return data


def test_config_files_equal_the_code_defaults():
    assert load_group("env/race.yaml") == yaml.safe_load(yaml.safe_dump(to_dict(EnvParams())))
    assert load_group("lidar/vlp16_front.yaml") == yaml.safe_load(yaml.safe_dump(to_dict(LidarParams())))
    assert load_group("rival/spline.yaml") == yaml.safe_load(yaml.safe_dump(to_dict(RivalParams())))
    assert load_group("reward/progress.yaml") == to_dict(RewardParams())
    assert load_group("logger/default.yaml") == to_dict(LoggerParams())
    assert load_group("collector/multi_sync.yaml") == yaml.safe_load(yaml.safe_dump(to_dict(CollectorParams())))
    ppo = yaml.safe_load(yaml.safe_dump(to_dict(PPOParams())))
    ppo.pop("warm_start")  # conf/algo/ppo.yaml leaves the warm start to conf/recipe/race.yaml (the recipe)
    assert load_group("algo/ppo.yaml") == ppo


def test_what_runs_is_the_groups_defaults_with_the_recipe_file_over_them():
    """uav-train's config is each group's yaml with conf/recipe/race.yaml laid over it, nothing else;
    recipe=none gives the groups' yaml as they are (plain PPO)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    from uav_torchrl.cli.app import CONFIG_PATH
    from uav_torchrl.cli.train_schema import register

    register()
    recipe = load_group("recipe/race.yaml")
    GlobalHydra.instance().clear()
    with initialize_config_dir(str(Path(CONFIG_PATH).resolve()), version_base=None):
        tuned = OmegaConf.to_container(compose("train"))
        plain = OmegaConf.to_container(compose("train", overrides=["recipe=none"]))
    GlobalHydra.instance().clear()
    for group in ("algo", "collector", "model", "train", "env"):
        for key, value in recipe[group].items():
            want = value if not isinstance(value, dict) else {**(plain[group][key] or {}), **value}
            assert tuned[group][key] == want, f"{group}.{key}"
        untouched = set(plain[group]) - set(recipe[group])
        assert {k: tuned[group][k] for k in untouched} == {k: plain[group][k] for k in untouched}, group
    assert plain["algo"]["lr"] == load_group("algo/ppo.yaml")["lr"] != tuned["algo"]["lr"]


def test_every_experiment_preset_composes_into_a_valid_training_config():
    """Each conf/experiment/*.yaml validates against the schema; the presets set what they say they set."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from uav_torchrl.cli.app import CONFIG_PATH
    from uav_torchrl.cli.schema import validate
    from uav_torchrl.cli.train_schema import TrainConfig, register

    register()
    presets = sorted(p.stem for p in (Path(CONFIG_PATH) / "experiment").glob("*.yaml"))
    assert {"paper", "quick", "random_tracks", "scratch"} <= set(presets)
    GlobalHydra.instance().clear()
    configs = {}
    with initialize_config_dir(config_dir=CONFIG_PATH, version_base=None):
        for name in presets:
            configs[name] = validate(compose("train", overrides=[f"experiment={name}"]), TrainConfig)
    assert configs["paper"].algo.warm_start.frames == 0 and configs["paper"].algo.epochs == 40
    curriculum = configs["random_tracks"]
    assert curriculum.track["name"] == "random" and curriculum.track["generator"]["per_episode"]
    assert curriculum.algo.warm_start.frames > 0  # the default recipe, on procedural tracks
    scratch = configs["scratch"]  # no planner in the learning signal: no warm start
    assert scratch.algo.warm_start.frames == 0 and scratch.env.spawn == "random_segment"
    assert scratch.env.state_frame == "heading" and len(scratch.env.gate_scales) > 1
    assert scratch.eval_env_params().gate_scales == (1.0,)  # judged on the nominal gates
    assert scratch.reward.gate_potential == 0.0  # with the per-step frame penalty, exploring policies hover
    last = scratch.train.stages[-1]  # the last stage: the std at its floor and a larger time cost (laps 3-6% faster)
    assert last["model"]["std"]["init"] == scratch.model.std.floor and last["reward"]["time"] > scratch.reward.time


def test_the_same_uav_eval_command_twice_gives_identical_episode_rows(tmp_path):
    """A checkpoint (the full chain, LiDAR noise, start and gate jitter, the rival): run to run, the
    per-episode rows are the same bit for bit, from a fresh interpreter and from this test process (whose
    random generators other tests have moved)."""
    checkpoint = Path(__file__).resolve().parents[1] / "checkpoints" / "ppo_pointnet_soccer_easy.pt"
    overrides = [f"checkpoint={checkpoint}", "episodes=2", "plot=false", "env.start_jitter.position_m=0.5",
                 "env.gate_jitter.position_m=0.3"]
    proc = run_cli("uav_torchrl.cli.eval", *overrides, f"hydra.run.dir={tmp_path / 'a'}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [json.loads((tmp_path / "a" / "eval.json").read_text())["per_episode"],
            eval_in_process(*overrides, f"hydra.run.dir={tmp_path / 'b'}")["per_episode"]]
    assert rows[0] == rows[1] and len(rows[0]) == 2
    assert rows[0][0]["seed"] != rows[0][1]["seed"] and rows[0][0]["steps"] > 50


def test_uav_bench_refuses_bad_parts_and_batch_sizes_before_any_work(tmp_path):
    from uav_torchrl.cli.bench import main

    for i, (override, message) in enumerate([("parts=[nope]", "unknown bench part(s) ['nope']"),
                                             ("batch_sizes=[0,4]", "take integers >= 1, got [0]"),
                                             ("collector_batch_sizes=[-2]", "take integers >= 1, got [-2]")]):
        parts = [] if override.startswith("parts=") else ["parts=[batch]"]
        code, err = run_main(main, *parts, override, f"hydra.run.dir={tmp_path / str(i)}")
        assert code == 2 and message in err, (override, code, err[-300:])
        assert not (tmp_path / str(i) / "bench.json").exists()
