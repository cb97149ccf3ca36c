"""uav-train for real: learning beats a random policy, checkpoints round-trip, resume, multirun, bad overrides."""

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from uav_torchrl.algo.checkpoint import load_actor, load_checkpoint
from uav_torchrl.cli.train import main as train_main
from uav_torchrl.models.policy import mean_module

from .cli_in_process import eval_in_process, run_main

DATA = Path(__file__).parent / "data"
EASY = [  # a 2-gate straight track, state-only, one process, short episodes
    f"env.track_file={DATA / 'two_gates.yaml'}", "rival=none", "collector=sync", "model=mlp", "transforms=none",
    "env.time_limit_s=12", "env.max_distance=15", "logger.tensorboard=false", "train.eval_episodes=2",
    "env.spawn=start", "env.start_jitter.position_m=0", "env.start_jitter.yaw_deg=0", "env.gate_jitter.position_m=0",
    "algo.warm_start.frames=0", "train.eval_env=null",
    "algo.anchor_coeff=0",  # no warm start here: the recipe's anchor would hold PPO to the random initial policy
]


def uav_train(*overrides, cwd: Path, timeout=600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "uav_torchrl.cli.train", *overrides], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def tiny(out: Path, total: int, *extra: str) -> list[str]:
    return [*EASY, f"collector.total_frames={total}", "collector.frames_per_batch=256", "algo.minibatch_size=128",
            "algo.epochs=2", "train.eval_every_frames=100000", "train.checkpoint_every_frames=512",
            f"hydra.run.dir={out}", *extra]


@pytest.fixture(scope="module")
def straight_run(tmp_path_factory) -> Path:
    """A 768-frame run without interruption: what a resumed run and a staged run must reproduce."""
    straight = tmp_path_factory.mktemp("straight") / "run"
    proc = uav_train(*tiny(straight, 768, "collector.reset_each_batch=true"), cwd=straight.parent)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return straight


@pytest.mark.xdist_group("straight_run")  # one worker runs the tests that share the run, and builds it once
def test_checkpoint_round_trip_and_resume_continue_the_run(tmp_path, straight_run, capsys):
    out = tmp_path / "run"
    first = uav_train(*tiny(out, 512, "collector.reset_each_batch=true"), cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    state = load_checkpoint(out / "checkpoints" / "last.pt")
    assert state["frames"] == 512 and state["batches"] == 2
    assert state["weights"] == {}  # a state-only run reads no shipped weights: none to check at load
    actor, config = load_actor(out / "checkpoints" / "final.pt")
    td = TensorDict({"state": torch.randn(5, 25)}, [5])
    again, _ = load_actor(out / "checkpoints" / "final.pt")
    torch.testing.assert_close(actor(td.clone())["loc"], again(td.clone())["loc"])
    assert config["collector"]["total_frames"] == 512

    resumed_dir = tmp_path / "resumed"
    resumed = uav_train(*tiny(resumed_dir, 768, "collector.reset_each_batch=true"),
                        f"resume={out / 'checkpoints' / 'last.pt'}", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert json.loads((resumed_dir / "summary.json").read_text())["frames"] == 768
    straight_dir = straight_run
    # the resumed run's third batch is the uninterrupted run's third batch
    a = (resumed_dir / "metrics.csv").read_text().splitlines()[-1].split(",")
    b = (straight_dir / "metrics.csv").read_text().splitlines()[-1].split(",")
    assert a[0] == b[0] == "768"
    r = load_checkpoint(resumed_dir / "checkpoints" / "final.pt")["actor"]
    s = load_checkpoint(straight_dir / "checkpoints" / "final.pt")["actor"]
    for k in s:
        torch.testing.assert_close(r[k], s[k])
    # determinism: the same seed with collector=sync gives the same first batches, run to run (every
    # column of metrics.csv but the frame rate: losses, returns, gates)
    def rows(run: Path, n: int) -> list[list[str]]:
        lines = (run / "metrics.csv").read_text().splitlines()
        fps = lines[0].split(",").index("fps")
        return [[v for i, v in enumerate(line.split(",")) if i != fps] for line in lines[1:n + 1]]

    assert rows(out, 2) == rows(straight_dir, 2) and len(rows(out, 2)) == 2

    # the same command into the same folder continues the run there (to a larger total_frames here), as
    # resume= did; once finished, it does nothing; a changed config is refused and nothing there changes
    again = uav_train(*tiny(out, 768, "collector.reset_each_batch=true"), cwd=tmp_path)
    assert again.returncode == 0, again.stderr[-3000:]
    assert f"continuing the run in {out}" in again.stdout
    assert rows(out, 3) == rows(straight_dir, 3)
    for k, v in load_checkpoint(out / "checkpoints" / "final.pt")["actor"].items():
        torch.testing.assert_close(v, s[k])
    kept = {p: p.read_bytes() for p in [out / "checkpoints" / "last.pt", out / "metrics.csv",
                                         out / ".hydra" / "overrides.yaml"]}
    # (the finished and the refused command stop before any training: run in this process)
    capsys.readouterr()
    code, err = run_main(train_main, *tiny(out, 768, "collector.reset_each_batch=true"))
    assert code == 0 and "is finished (768 frames" in capsys.readouterr().out, err[-3000:]
    code, err = run_main(train_main, *tiny(out, 768, "collector.reset_each_batch=true", "algo.lr=0.001"))
    assert code == 2
    assert err.strip().splitlines()[-1] == (
        f"error: run folder {out} holds another run ({out / 'checkpoints' / 'last.pt'}, 768 frames) whose config "
        f"differs in algo.lr; choose another hydra.run.dir, or resume={out / 'checkpoints' / 'last.pt'} to "
        "continue that run with this config")
    assert {p: p.read_bytes() for p in kept} == kept

    # the trained checkpoint evaluates through uav-eval, against the baseline fields of eval.json
    ev_dir = tmp_path / "eval"
    summary = eval_in_process(f"checkpoint={straight_dir / 'checkpoints' / 'final.pt'}", "episodes=2",
                              f"env.track_file={DATA / 'two_gates.yaml'}", "rival=none", "env.time_limit_s=5", "record=true",
                              f"hydra.run.dir={ev_dir}")
    assert summary["episodes"] == 2 and summary["checkpoint"].endswith("final.pt")
    assert {"completion_rate", "gates_passed_mean", "collision_rate", "lap_time_median_s"} <= set(summary)
    assert (ev_dir / "topdown.png").is_file()
    from uav_torchrl.recording import read_episode

    steps = read_episode(ev_dir / "episodes" / "ep_0.mcap")["/rl/step"]
    assert len(steps["value"]) == summary["per_episode"][0]["steps"]  # the critic's value of every step
    assert all(v == v for v in steps["value"])


def test_bad_overrides_fail_clearly(tmp_path):
    neg = uav_train("algo.lr=-1", f"hydra.run.dir={tmp_path / 'a'}", cwd=tmp_path)  # the real command line once
    assert neg.returncode == 2 and "algo.lr must be > 0" in neg.stderr
    table = [  # (overrides, exit code, what stderr says); the same entry point, run in this process
        (["algo.learning_rate=1"], 1, "learning_rate"),
        (["collector.kind=gpu"], 2, "collector.kind must be one of"),
        ([f"resume={tmp_path / 'nope.pt'}"], 2, "does not exist"),
        (["train.eval_env={spawn: sky}"], 2, "env.spawn must be one of"),
        (["model=pointnet", "model.encoder.pretrained=null"], 2, "model.encoder.freeze=true needs"),
        (["collector.envs_per_worker=3", "collector.frames_per_batch=256"], 2, "multiple of the envs it collects from"),
        (["collector.total_frames=768", "collector.frames_per_batch=256", "train.stages=[{from_frames:900}]"], 2,
         "train.stages[0].from_frames=900 must lie between"),
    ]
    for i, (overrides, code, message) in enumerate(table):
        got, err = run_main(train_main, *overrides, f"hydra.run.dir={tmp_path / str(i)}")
        assert got == code and message in err, (overrides, got, err[-500:])
        assert not (tmp_path / str(i) / "checkpoints").exists()


def test_two_job_multirun_completes(tmp_path):
    sweep = tmp_path / "sweep"
    proc = uav_train("-m", "seed=0,1", *tiny(tmp_path / "unused", 256)[:-1], f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for job in ("0", "1"):
        assert json.loads((sweep / job / "summary.json").read_text())["frames"] == 256


@pytest.mark.slow  # ~75 s: the largest test; make test-all runs it (every other training test still trains)
def test_short_training_clearly_beats_a_random_policy(tmp_path):
    """~8k frames of state-only PPO on two gates straight ahead vs uniform random actions, same seeds."""
    import numpy as np

    from uav_torchrl.envs.gate_race import GateRaceEnv

    out = tmp_path / "run"
    proc = uav_train(*EASY, "collector.total_frames=8192", "collector.frames_per_batch=2048", "algo.minibatch_size=256",
                     "algo.epochs=10", "model.std.init=0.3", "train.eval_every_frames=100000",
                     f"hydra.run.dir={out}", cwd=tmp_path, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    actor, _ = load_actor(out / "checkpoints" / "final.pt")
    env = GateRaceEnv(env={"track_file": str(DATA / "two_gates.yaml"), "time_limit_s": 12, "max_distance": 15},
                      rival={"enabled": False})
    rng = np.random.default_rng(0)

    def episode_return(policy, seed):
        obs, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(policy(obs))
            total, done = total + r, term or trunc
        return total

    def trained(obs):
        td = TensorDict({"state": torch.as_tensor(obs["state"])}, [])
        from torchrl.envs.utils import ExplorationType, set_exploration_type

        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            return actor(td)["action"].numpy()

    seeds = range(4)
    learned = np.mean([episode_return(trained, s) for s in seeds])
    random = np.mean([episode_return(lambda o: rng.uniform(-1, 1, 4).astype(np.float32), s) for s in seeds])
    assert learned > random + 5.0, (learned, random)


@pytest.mark.slow  # ~23 s; test_two_job_multirun_completes covers multirun in the fast suite
def test_parallel_multirun_with_the_joblib_launcher(tmp_path):
    sweep = tmp_path / "sweep"
    proc = uav_train("-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "seed=0,1",
                     *tiny(tmp_path / "unused", 256)[:-1], f"hydra.sweep.dir={sweep}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert all((sweep / job / "checkpoints" / "final.pt").is_file() for job in ("0", "1"))


@pytest.mark.slow  # ~35 s, most of it starting Ray; make test-all runs it
def test_ray_collector_against_a_local_ray_instance(tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "run"
    overrides = [o.replace("collector=sync", "collector=ray") for o in tiny(out, 512, "env.time_limit_s=5")]
    proc = uav_train(*overrides, "collector.workers=2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads((out / "summary.json").read_text())["frames"] == 512


def test_training_records_every_kth_episode_to_mcap(tmp_path):
    from uav_torchrl.recording import read_episode

    out = tmp_path / "run"
    proc = uav_train(*tiny(out, 512, "env.time_limit_s=2", "train.record_every_episodes=2", "collector.envs_per_worker=1"),
                     cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    files = sorted((out / "episodes").glob("ep_*.mcap"))
    assert files and not list((out / "episodes").glob("*.part"))
    ep = read_episode(files[0])
    assert ep["complete"] and ep["topics"]["/rl/step"] > 0


def test_pointnet_fine_tuned_end_to_end_trains_the_encoder_and_evaluates(tmp_path):
    """model.encoder.freeze=false: the encoder is part of the actor, PPO changes it, uav-eval loads it."""
    out = tmp_path / "run"
    proc = uav_train(*tiny(out, 256, "model=pointnet", "transforms=raw", "model.encoder.freeze=false",
                           "model.encoder.shared=true"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    from transforms.pointnet import load_pointnet_encoder

    shipped = load_pointnet_encoder().state_dict()
    state = load_checkpoint(out / "checkpoints" / "final.pt")
    assert set(state["weights"]) == {"pointnet_encoder.pt"}  # the raw chain reads the encoder file only
    trained = state["actor"]
    enc = {k.split("module.encoder.", 1)[1]: v for k, v in trained.items() if "module.encoder." in k}
    assert set(enc) == set(shipped)
    assert any(not torch.equal(enc[k], shipped[k]) for k in shipped)  # fine-tuned, starting from the shipped one
    ev = eval_in_process(f"checkpoint={out / 'checkpoints' / 'final.pt'}", "episodes=1", "rival=none",
                         f"env.track_file={DATA / 'two_gates.yaml'}", "env.time_limit_s=3", "plot=false",
                         f"hydra.run.dir={tmp_path / 'eval'}")
    assert ev["episodes"] == 1


def test_train_select_final_keeps_the_last_weights_as_best(tmp_path):
    """train.select=final: the periodic evaluations are logged, and best.pt holds the final weights."""
    out = tmp_path / "run"
    proc = uav_train(*tiny(out, 512, "train.select=final", "train.eval_every_frames=256", "train.eval_episodes=1"),
                     cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    best, final = (load_checkpoint(out / "checkpoints" / name) for name in ("best.pt", "final.pt"))
    assert best["frames"] == final["frames"] == 512
    assert all(torch.equal(a, b) for a, b in zip(best["actor"].values(), final["actor"].values()))
    assert "eval/completion_rate" in (out / "metrics.csv").read_text().splitlines()[0]


def test_warm_started_run_evaluates_the_imitated_policy_first(tmp_path, capsys):
    """algo.warm_start: DAgger before PPO, warm_start.json, an evaluation at frame 0 that can be best.pt."""
    out = tmp_path / "run"
    proc = uav_train(*tiny(out, 256, "algo.warm_start.frames=300", "algo.warm_start.rounds=2",
                           "algo.warm_start.epochs=2", "algo.warm_start.critic_batches=1", "collector.workers=1",
                           "env.observed_gates=3", "env.state_frame=heading", "lidar.rate_hz=10"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    warm = json.loads((out / "warm_start.json").read_text())
    assert [r["flown_by"] for r in warm["rounds"]] == ["teacher", "student"] and warm["rounds"][-1]["frames"] == 300
    first = (out / "metrics.csv").read_text().splitlines()
    header, row0 = first[0].split(","), first[1].split(",")
    assert row0[0] == "0" and row0[header.index("eval/gates_passed_mean")] != ""
    assert (out / "checkpoints" / "best.pt").is_file()
    # uav-eval takes the observation layout the policy was trained with (3 observed gates, the heading frame)
    capsys.readouterr()
    eval_in_process(f"checkpoint={out / 'checkpoints' / 'best.pt'}", "episodes=1", "rival=none",
                    f"env.track_file={DATA / 'two_gates.yaml'}", "env.time_limit_s=3", "plot=false",
                    f"hydra.run.dir={tmp_path / 'eval'}")
    said = capsys.readouterr().out
    assert "trained with env.observed_gates=3" in said and "trained with env.state_frame=heading" in said
    # the LiDAR's rate is a condition of the evaluation: said, and left as asked
    assert "trained with lidar.rate_hz=10.0; evaluating with lidar.rate_hz=None" in said


def test_shipped_checkpoint_flies_a_lap_from_a_fresh_clone(tmp_path):
    """checkpoints/ppo_pointnet_soccer_easy.pt with the shipped transform weights: one evaluated lap."""
    ckpt = Path(__file__).resolve().parents[1] / "checkpoints" / "ppo_pointnet_soccer_easy.pt"
    ev = eval_in_process(f"checkpoint={ckpt}", "episodes=1", "plot=false", f"hydra.run.dir={tmp_path / 'eval'}")
    assert ev["completion_rate"] == 1.0 and ev["collision_rate"] == 0.0
    assert ev["lap_time_median_s"] <= 0.8 * ev["baseline_lap_time_median_s"]


def test_shipped_scratch_checkpoint_laps_ahead_of_the_rival_and_was_trained_without_a_planner(tmp_path):
    """checkpoints/ppo_mlp_scratch.pt: PPO from scratch (no warm start), state only, in the heading frame."""
    ckpt = Path(__file__).resolve().parents[1] / "checkpoints" / "ppo_mlp_scratch.pt"
    config = load_checkpoint(ckpt)["config"]
    assert config["algo"]["warm_start"]["frames"] == 0 and config["env"]["state_frame"] == "heading"
    ev = eval_in_process(f"checkpoint={ckpt}", "episodes=2", "num_envs=2", "env.start_jitter.position_m=0.5",
                         "env.gate_jitter.position_m=0.3", "plot=false", f"hydra.run.dir={tmp_path / 'eval'}")
    assert ev["completion_rate"] == 1.0 and ev["collision_rate"] == 0.0
    assert ev["lap_time_median_s"] < ev["baseline_lap_time_median_s"]


def test_shipped_pointnet_scratch_checkpoint_laps_from_the_point_cloud_chain_without_a_planner(tmp_path):
    """checkpoints/ppo_pointnet_scratch.pt: PPO-PointNet from scratch (no warm start), the full chain, the LiDAR at 10 Hz."""
    ckpt = Path(__file__).resolve().parents[1] / "checkpoints" / "ppo_pointnet_scratch.pt"
    config = load_checkpoint(ckpt)["config"]
    assert config["algo"]["warm_start"]["frames"] == 0 and config["model"]["use_features"]
    assert [t["name"] for t in config["transforms"]] == ["VoxelDownsample", "ScoreDenoise", "PointSegmentation"]
    ev = eval_in_process(f"checkpoint={ckpt}", "episodes=2", "num_envs=2", "lidar.rate_hz=10", "env.start_jitter.position_m=0.5",
                         "env.gate_jitter.position_m=0.3", "plot=false", f"hydra.run.dir={tmp_path / 'eval'}")
    assert ev["completion_rate"] == 1.0 and ev["collision_rate"] == 0.0
    assert ev["lap_time_median_s"] < ev["baseline_lap_time_median_s"]


def test_shipped_random_track_checkpoint_laps_an_unseen_track_ahead_of_the_rival(tmp_path, capsys):
    """checkpoints/ppo_pointnet_random_tracks.pt (the curriculum) on a procedural track it never trained on."""
    ckpt = Path(__file__).resolve().parents[1] / "checkpoints" / "ppo_pointnet_random_tracks.pt"
    ev = eval_in_process(f"checkpoint={ckpt}", "episodes=1", "track=random", "seed=500000", "env.time_limit_s=40", "plot=false",
                         f"hydra.run.dir={tmp_path / 'eval'}")
    assert "trained with env.observed_gates=3" in capsys.readouterr().out  # the curriculum observes 3 gates
    assert ev["track"] == "random" and ev["completion_rate"] == 1.0 and ev["collision_rate"] == 0.0
    assert ev["lap_time_median_s"] < ev["baseline_lap_time_median_s"]


def test_shipped_random_track_checkpoint_laps_a_hand_drawn_track_it_never_trained_on(tmp_path):
    """checkpoints/ppo_pointnet_random_tracks.pt on the kidney (conf/track/held_out/): its concave bay is the
    drawn tracks' hardest turn; the policy laps it with the rival flying, ahead of the rival."""
    root = Path(__file__).resolve().parents[1]
    ev = eval_in_process(f"checkpoint={root / 'checkpoints' / 'ppo_pointnet_random_tracks.pt'}", "episodes=1",
                         f"env.track_file={root / 'conf' / 'track' / 'held_out' / 'kidney.yaml'}", "env.time_limit_s=60",
                         "plot=false", f"hydra.run.dir={tmp_path / 'eval'}")
    assert ev["track"] == "kidney" and ev["completion_rate"] == 1.0 and ev["collision_rate"] == 0.0
    assert ev["lap_time_median_s"] < ev["baseline_lap_time_median_s"]


def test_training_on_batched_envs_collects_n_races_per_process_and_evaluates_them_as_a_batch(tmp_path):
    out = tmp_path / "run"
    proc = uav_train(*tiny(out, 512, "collector.envs_per_worker=4", "train.eval_every_frames=512",
                           "train.eval_episodes=4"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = (out / "metrics.csv").read_text().splitlines()
    header = rows[0].split(",")
    last = dict(zip(header, rows[-1].split(",")))
    assert last["frames"] == "512" and last["eval/completion_rate"] != ""
    assert load_checkpoint(out / "checkpoints" / "final.pt")["frames"] == 512


def test_batched_collection_settings_are_refused_clearly():
    from uav_torchrl.algo.config import CollectorParams, RunParams
    from uav_torchrl.envs.torchrl_env import EnvFactory

    with pytest.raises(ValueError, match=r"multiple of the envs it collects from \(3: collector.workers"):
        CollectorParams(kind="sync", total_frames=512, frames_per_batch=256, envs_per_worker=3)
    with pytest.raises(ValueError, match=r"multiple of the envs it collects from \(8"):
        CollectorParams(kind="multi_sync", total_frames=512, frames_per_batch=260, workers=2, envs_per_worker=4)
    with pytest.raises(ValueError, match="envs_per_worker must be >= 1, got 0"):
        CollectorParams(envs_per_worker=0)
    with pytest.raises(ValueError, match="records one unbatched env"):
        EnvFactory({}, record=("episodes", 1), num_envs=4)
    from uav_torchrl.cli.train_schema import TrainConfig

    with pytest.raises(ValueError, match=r"record_every_episodes=2 records one unbatched env per worker: it needs "
                                         r"collector.envs_per_worker=1 \(got 4\)"):
        TrainConfig(train=RunParams(record_every_episodes=2), collector=CollectorParams(envs_per_worker=4))


def test_multi_process_collection_lets_episodes_run_across_batches(tmp_path):
    """collector=multi_sync with two worker processes trains to the end and writes its files. TorchRL's
    multi-process collectors reset every env in ``set_seed``: reseeding them between batches cut each episode
    at the batch boundary, so a 1 s timer (20 steps) never fired with 16 steps per env per batch. Each of the
    8 envs must end an episode (the timer, if nothing else) within 4 batches."""
    out = tmp_path / "run"
    overrides = [o.replace("collector=sync", "collector=multi_sync") for o in tiny(out, 512)]
    proc = uav_train(*overrides, "collector.workers=2", "collector.envs_per_worker=4", "collector.frames_per_batch=128",
                     "env.time_limit_s=1", "algo.epochs=1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads((out / "summary.json").read_text()) == {"frames": 512, "batches": 4, "interrupted": False}
    assert (out / "curves.png").is_file()
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert len(rows) == 4
    assert sum(int(r["train/episodes"]) for r in rows) >= 8, [r["train/episodes"] for r in rows]


@pytest.mark.xdist_group("straight_run")
def test_stages_in_one_run_continue_like_a_resume_and_switch_the_config(tmp_path, straight_run, capsys):
    """train.stages: with no override, two stages give the uninterrupted run's weights (the resume is exact);
    an override applies from its frame on; the run's best.pt and final.pt are its stages'; rerunning the
    command skips the finished stages, and with a larger collector.total_frames continues the last one."""
    straight = straight_run
    staged = tmp_path / "staged"
    args = tiny(staged, 768, "collector.reset_each_batch=true", "train.stages=[{from_frames:512}]")
    proc = uav_train(*args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert [load_checkpoint(staged / f"stage{k}" / "checkpoints" / "last.pt")["frames"] for k in (0, 1)] == [512, 768]
    a = load_checkpoint(straight / "checkpoints" / "final.pt")["actor"]
    b = load_checkpoint(staged / "checkpoints" / "final.pt")["actor"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    capsys.readouterr()
    code, err = run_main(train_main, *args)  # the same command again, in this process: it trains nothing
    said = capsys.readouterr().out
    assert code == 0 and "stage" not in said.split("{")[0], err[-3000:]
    assert json.loads(said.strip().splitlines()[-1])["frames"] == 768
    longer = [a.replace("collector.total_frames=768", "collector.total_frames=1024") for a in args]
    assert longer != args
    code, err = run_main(train_main, *longer)  # a later end: the last stage goes on from its last.pt
    assert code == 0, err[-3000:]
    assert load_checkpoint(staged / "stage1" / "checkpoints" / "last.pt")["frames"] == 1024
    assert not (staged / "stage2").exists()
    assert load_checkpoint(staged / "checkpoints" / "final.pt")["frames"] == 1024
    moved = [a.replace("from_frames:512", "from_frames:640") for a in longer]
    code, err = run_main(train_main, *moved)  # a switch the run has passed cannot move
    assert code != 0 and "a switch cannot move once the run has passed it" in err, err[-3000:]

    switched = tmp_path / "switched"
    proc = uav_train(*tiny(switched, 768, "train.stages=[{from_frames:512,env:{spawn:random_segment}}]"),
                     "train.eval_every_frames=256", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    configs = [load_checkpoint(switched / f"stage{k}" / "checkpoints" / "last.pt")["config"] for k in (0, 1)]
    assert [c["env"]["spawn"] for c in configs] == ["start", "random_segment"]
    stage_bests = [p for p in sorted(switched.glob("stage*/checkpoints/best.pt"))]
    assert stage_bests and (switched / "checkpoints" / "best.pt").read_bytes() == stage_bests[-1].read_bytes()


@pytest.mark.xdist_group("straight_run")
def test_the_anchor_holds_ppo_near_the_policy_it_started_from_and_a_resume_keeps_its_reference(tmp_path, straight_run):
    """algo.anchor_coeff: the same 768 frames as the straight run, PPO plus the KL to the first policy: the
    means drift far less from it (on fixed random states); the reference rides in the checkpoints, so a resumed run (from 512 frames)
    ends on the uninterrupted anchored run's weights."""
    held = tmp_path / "held"
    proc = uav_train(*tiny(held, 768, "collector.reset_each_batch=true", "algo.anchor_coeff=100"), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "loss/anchor" in (held / "metrics.csv").read_text().splitlines()[0]
    states = TensorDict({"state": torch.randn(256, 25, generator=torch.Generator().manual_seed(0))}, [256])

    def drift(run: Path) -> float:
        actor, _ = load_actor(run / "checkpoints" / "final.pt")
        reference, _ = load_actor(run / "checkpoints" / "final.pt")
        mean_module(reference).load_state_dict(load_checkpoint(held / "checkpoints" / "final.pt")["extra"]["anchor"])
        with torch.no_grad():
            return float((mean_module(actor)(states.clone())["loc"] - mean_module(reference)(states.clone())["loc"]).abs().mean())

    assert drift(held) < 0.3 * drift(straight_run), (drift(held), drift(straight_run))  # 0.19 on 2026-12-21
    resumed = tmp_path / "resumed"
    proc = uav_train(*tiny(resumed, 768, "collector.reset_each_batch=true", "algo.anchor_coeff=100"),
                     f"resume={held / 'checkpoints' / 'step_512.pt'}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    a, b = (load_checkpoint(run / "checkpoints" / "final.pt") for run in (held, resumed))
    assert all(torch.equal(a["extra"]["anchor"][k], v) for k, v in b["extra"]["anchor"].items())
    for k, v in a["actor"].items():
        torch.testing.assert_close(b["actor"][k], v)
