"""Bad input to the public constructors: each is refused with one line that names the value and says
what would be valid, before any work. The table below is the record of the inputs tried; the command
lines' tables are in test_cli.py, test_train.py and test_dataset.py.
"""

import math

import pytest

from transforms import (GroundRemoval, LidarNoise, PointNetEncoder, PointNetFeatures, PointSegmentation, ScoreDenoise,
                        ScoreDenoiseNet, VoxelDownsample)
from uav_torchrl.algo.config import CollectorParams, PPOParams, RunParams, WarmStartParams
from uav_torchrl.envs.baseline import BaselinePolicy
from uav_torchrl.envs.batch import GateRaceBatch, GateRaceVecEnv
from uav_torchrl.envs.config import ActionParams, EnvParams, JitterParams
from uav_torchrl.envs.gate_race import GateRaceEnv
from uav_torchrl.envs.reward import RewardParams
from uav_torchrl.envs.torchrl_env import EnvFactory, make_torchrl_env
from uav_torchrl.files.run_lock import RunLock
from uav_torchrl.models.config import EncoderParams, ModelParams, StdSchedule
from uav_torchrl.sim.controller import ControllerGains
from uav_torchrl.sim.lidar import LidarNoiseParams, LidarParams
from uav_torchrl.sim.quadrotor import QuadrotorParams
from uav_torchrl.sim.rival import RivalParams
from uav_torchrl.sim.track import TrackError
from uav_torchrl.sim.world_params import WindParams, WorldParams

NAN = math.nan

TABLE = [  # (what is built, how, the exception, words the one line must hold: the value and what is valid)
    ("ActionParams", lambda: ActionParams(max_speed=0), ValueError, ["max_speed", "> 0", "got 0"]),
    ("JitterParams", lambda: JitterParams(position_m=-1), ValueError, [">= 0", "position_m=-1"]),
    ("EnvParams.spawn", lambda: EnvParams(spawn="sideways"), ValueError, ["env.spawn must be one of", "'sideways'"]),
    ("EnvParams.state_frame", lambda: EnvParams(state_frame="world"), ValueError, ["env.state_frame must be one of", "'world'"]),
    ("EnvParams.gate_scales", lambda: EnvParams(gate_scales=[1.0, 0.1]), ValueError, ["env.gate_scales must be", "[1.0, 0.1]"]),
    ("EnvParams.time_limit_s", lambda: EnvParams(time_limit_s=0), ValueError, ["time_limit_s must be > 0", "0"]),
    ("EnvParams.laps", lambda: EnvParams(laps=0), ValueError, ["env.laps", ">= 1", "got 0"]),
    ("RewardParams", lambda: RewardParams(crash=NAN), ValueError, ["reward.crash must be finite", "nan"]),
    ("RivalParams", lambda: RivalParams(max_speed=0), ValueError, ["rival.max_speed", "> 0", "got 0"]),
    ("RivalParams.climb_fraction", lambda: RivalParams(climb_fraction=0.0), ValueError,
     ["rival.climb_fraction must lie in (0, 1)", "got 0.0"]),
    ("ControllerGains.rate_p", lambda: ControllerGains(rate_p=-1.0), ValueError, ["controller.rate_p", ">= 0", "-1.0"]),
    ("ControllerGains.max_tilt_deg", lambda: ControllerGains(max_tilt_deg=95.0), ValueError, ["(0, 89)", "95.0"]),
    ("QuadrotorParams", lambda: QuadrotorParams(mass=0), ValueError, ["quadrotor.mass must be > 0", "got 0"]),
    ("LidarParams.range", lambda: LidarParams(range_max=0), ValueError, ["0 < range_min < range_max", "0"]),
    ("LidarParams.channels", lambda: LidarParams(channels=0), ValueError, [">= 1 channel", "0 x"]),
    ("LidarParams.rate_hz", lambda: LidarParams(rate_hz=-5.0), ValueError, ["lidar.rate_hz", "positive number", "-5.0"]),
    ("LidarParams.rate_hz divides", lambda: LidarParams(rate_hz=7.0).steps_per_scan(20), ValueError,
     ["lidar.rate_hz=7.0", "control_hz=20", "[20, 10, 5, 4, 2, 1]"]),
    ("LidarNoiseParams.range_sigma", lambda: LidarNoiseParams(range_sigma=NAN), ValueError, ["range_sigma", ">= 0", "nan"]),
    ("LidarNoiseParams.dropout", lambda: LidarNoiseParams(dropout=1.5), ValueError, ["[0, 1]", "1.5"]),
    ("WindParams.gust_sigma", lambda: WindParams(gust_sigma=-1.0), ValueError, ["gust_sigma", ">= 0", "-1.0"]),
    ("WindParams.gust_time_constant", lambda: WindParams(gust_time_constant=0.0), ValueError, ["> 0", "0.0"]),
    ("WindParams.steady", lambda: WindParams(steady=(1.0, 2.0)), ValueError, ["3 finite numbers", "[1.0, 2.0]"]),
    ("WorldParams.rates", lambda: WorldParams(control_hz=7), ValueError, ["multiple of control_hz", "(7)"]),
    ("WorldParams.field_size", lambda: WorldParams(field_size=(0.0, 68.0)), ValueError, ["field_size", "> 0", "[0.0, 68.0]"]),
    ("WorldParams.gate_depth", lambda: WorldParams(gate_depth=-0.1), ValueError, ["gate_depth must be > 0", "-0.1"]),
    ("ModelParams.hidden", lambda: ModelParams(hidden=[]), ValueError, ["model.hidden", "non-empty", "[]"]),
    ("ModelParams.distribution", lambda: ModelParams(distribution="beta"), ValueError, ["one of", "'beta'"]),
    ("StdSchedule", lambda: StdSchedule(init=0), ValueError, ["0 < floor <= init", "init=0"]),
    ("EncoderParams.widths", lambda: EncoderParams(widths=[]), ValueError, ["model.encoder.widths", "non-empty", "[]"]),
    ("EncoderParams.freeze", lambda: EncoderParams(pretrained=None), ValueError, ["needs model.encoder.pretrained"]),
    ("WarmStartParams", lambda: WarmStartParams(rounds=0), ValueError, ["algo.warm_start needs", "rounds"]),
    ("WarmStartParams.teacher_launch", lambda: WarmStartParams(teacher_launch="fast"), ValueError,
     ["algo.warm_start.teacher_launch must be one of", "'fast'"]),
    ("WarmStartParams.teacher_moving", lambda: WarmStartParams(teacher_moving="dodge"), ValueError,
     ["algo.warm_start.teacher_moving must be one of", "'dodge'"]),
    ("WarmStartParams.teacher_climb_fraction", lambda: WarmStartParams(teacher_climb_fraction=1.0), ValueError,
     ["algo.warm_start.teacher_climb_fraction must lie in (0, 1)", "got 1.0"]),
    ("PPOParams.clip_epsilon", lambda: PPOParams(clip_epsilon=1.5), ValueError, ["(0, 1)", "1.5"]),
    ("PPOParams.critic_loss", lambda: PPOParams(critic_loss="huber"), ValueError, ["one of", "'huber'"]),
    ("PPOParams.anchor_coeff", lambda: PPOParams(anchor_coeff=-1.0), ValueError, ["algo.anchor_coeff must be >= 0", "-1.0"]),
    ("CollectorParams.kind", lambda: CollectorParams(kind="async"), ValueError, ["collector.kind must be one of", "'async'"]),
    ("CollectorParams.frames", lambda: CollectorParams(frames_per_batch=100, total_frames=50), ValueError,
     ["frames_per_batch (100)", "<= collector.total_frames (50)"]),
    ("CollectorParams.envs", lambda: CollectorParams(frames_per_batch=100, envs_per_worker=3), ValueError,
     ["multiple of the envs", "(6:"]),
    ("CollectorParams.worker_timeout_s", lambda: CollectorParams(worker_timeout_s=0), ValueError,
     ["collector.worker_timeout_s must be >= 1", "got 0"]),
    ("RunParams", lambda: RunParams(eval_episodes=0), ValueError, ["train.eval_episodes must be >= 1", "got 0"]),
    ("RunParams.select", lambda: RunParams(select="newest"), ValueError, ["train.select must be one of", "'final'", "'newest'"]),
    ("GateRaceEnv.track", lambda: GateRaceEnv(track="nope"), TrackError, ["unknown track 'nope'", "available"]),
    ("GateRaceEnv.env key", lambda: GateRaceEnv(env={"bogus": 1}), ValueError, ["['bogus']", "valid keys"]),
    ("GateRaceBatch", lambda: GateRaceBatch(0), ValueError, ["num_envs must be an integer >= 1", "got 0"]),
    ("GateRaceVecEnv", lambda: GateRaceVecEnv(-2), ValueError, ["num_envs must be an integer >= 1", "got -2"]),
    ("make_torchrl_env", lambda: make_torchrl_env({}, num_envs=0), ValueError, ["num_envs must be None or", "got 0"]),
    ("EnvFactory.backend", lambda: EnvFactory({}, backend="jax"), ValueError, ["backend must be one of", "'jax'"]),
    ("EnvFactory.record", lambda: EnvFactory({}, record=("x", 1), num_envs=4), ValueError, ["one unbatched env", "4"]),
    ("BaselinePolicy", lambda: BaselinePolicy(GateRaceEnv(rival={"enabled": False}), tracking="clock"), ValueError,
     ["tracking must be one of", "'clock'"]),
    ("VoxelDownsample.voxel_size", lambda: VoxelDownsample(voxel_size=0, max_points=512), ValueError, ["voxel_size", "0"]),
    ("VoxelDownsample.max_points", lambda: VoxelDownsample(voxel_size=0.1, max_points=0), ValueError, ["max_points", "0"]),
    ("GroundRemoval", lambda: GroundRemoval(distance_threshold=-1.0), ValueError, ["distance_threshold", "-1.0"]),
    ("LidarNoise", lambda: LidarNoise(range_sigma=-1), ValueError, ["range_sigma must be a finite number >= 0", "-1"]),
    ("ScoreDenoiseNet", lambda: ScoreDenoiseNet(k=0), ValueError, ["k", ">= 1", "0"]),
    ("ScoreDenoise", lambda: ScoreDenoise(model="net.pt"), (ValueError, TypeError), ["model", "ScoreDenoiseNet"]),
    ("PointSegmentation", lambda: PointSegmentation(), ValueError, ["exactly one of model= or weights="]),
    ("PointNetEncoder", lambda: PointNetEncoder(in_dim=0), ValueError, ["in_dim", "0"]),
    ("PointNetFeatures", lambda: PointNetFeatures(weights="/no/such/encoder.pt"), (ValueError, FileNotFoundError),
     ["/no/such/encoder.pt"]),
]


@pytest.mark.parametrize("name, build, error, words", TABLE, ids=[row[0] for row in TABLE])
def test_bad_input_is_refused_in_one_line_naming_the_value(name, build, error, words):
    with pytest.raises(error) as info:
        build()
    message = str(info.value)
    assert "\n" not in message, message
    for word in words:
        assert word in message, (word, message)


def test_a_run_folder_that_is_a_file_is_refused_in_one_line(tmp_path):
    (tmp_path / "run").write_text("not a folder")
    with pytest.raises(OSError) as info:
        RunLock(tmp_path / "run")
    assert str(tmp_path / "run") in str(info.value)


CLI_TABLE = [  # (app, override, exit code, what the last line of stderr says); uav-eval, uav-train, uav-dataset
    # and uav-bench have their tables beside their tests
    ("pretrain", "task=classify", 2, "task"),
    ("pretrain", "data=/no/such/dataset", 2, "/no/such/dataset"),
    ("replay", "path=/no/such/episode.mcap", 2, "/no/such/episode.mcap"),
    ("replay", "video_fps=0", 2, "video_fps"),
]


@pytest.mark.parametrize("app, override, code, words", CLI_TABLE, ids=[f"{r[0]}:{r[1]}" for r in CLI_TABLE])
def test_every_other_cli_refuses_bad_input_in_one_line_before_writing(tmp_path, app, override, code, words):
    import importlib

    from .cli_in_process import run_main

    main = importlib.import_module(f"uav_torchrl.cli.{app}").main
    extra = ["path=/no/such/episode.mcap"] if app == "replay" and not override.startswith("path=") else []
    got, err = run_main(main, override, *extra, f"hydra.run.dir={tmp_path / 'run'}")
    last = err.strip().splitlines()[-1] if err.strip() else ""
    assert got == code and last.startswith("error: ") and words in last, (got, err[-500:])
    assert not [p for p in (tmp_path / "run").glob("*") if p.name not in (".hydra", ".lock", f"{app}.log")]


def test_uav_compare_refuses_bad_arguments_in_one_line(tmp_path, capsys):
    from uav_torchrl.cli.compare import main

    for argv, words in ((["no-equals-sign"], "is not LABEL=RUN_DIR"), (["a=/no/such/run"], "/no/such/run"),
                        (["a=/no/such/run", "--max-frames", "0"], "--max-frames must be a positive")):
        assert main(argv + ["--out", str(tmp_path / "c.png")]) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert err and words in err[-1], (argv, err)
    assert not (tmp_path / "c.png").exists()
