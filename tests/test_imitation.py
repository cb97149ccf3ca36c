"""Imitation warm start: the path-tracking teacher, DAgger rounds, and a student that flies the gates."""

import math
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from uav_torchrl.algo.config import WarmStartParams
from uav_torchrl.algo.imitation import TEACHER_KEY, collect_demonstrations, dagger
from uav_torchrl.envs.baseline import BaselinePolicy
from uav_torchrl.envs.gate_race import GateRaceEnv
from uav_torchrl.envs.torchrl_env import EnvFactory
from uav_torchrl.models.config import ModelParams
from uav_torchrl.models.policy import make_actor_critic
from uav_torchrl.sim.rival import RivalParams

DATA = Path(__file__).parent / "data"

CFG = {"env": {"track_file": str(DATA / "two_gates.yaml"), "time_limit_s": 6.0, "max_distance": 15.0},
       "rival": {"enabled": False}}


def test_path_tracking_teacher_flies_the_lap_faster_than_the_rival():
    env = GateRaceEnv(track="soccer_easy", rival={"enabled": False})
    teacher = BaselinePolicy(env, RivalParams(max_speed=15.0, max_accel=10.0), tracking="path")
    env.reset(seed=0)
    teacher.reset()
    done = False
    while not done:
        _, _, term, trunc, info = env.step(teacher())
        done = term or trunc
    assert info["completed"] and not info["crashed"]
    assert info["lap_time_s"] < 0.8 * 15.96  # the rival planner's lap (README), by the ratio the race asks


def _first_gate_and_lap(launch: str) -> tuple[float, dict]:
    env = GateRaceEnv(track="soccer_easy", rival={"enabled": False})
    teacher = BaselinePolicy(env, RivalParams(max_speed=15.0, max_accel=14.0), tracking="path", launch=launch)
    env.reset(seed=0)
    teacher.reset()
    first, done = None, False
    while not done:
        _, _, term, trunc, info = env.step(teacher())
        if first is None and info["gates_passed"] >= 1:
            first = env.t
        done = term or trunc
    return first, info


def test_the_direct_launch_reaches_the_first_gate_sooner_and_still_laps():
    """From a standstill the path's schedule starts at 0 m/s; flying straight at the first gate at the speed
    cap takes ~0.5 s off the first gate and the lap (measured: 1.05 vs 1.60 s, 9.35 vs 9.85 s)."""
    first_path, path = _first_gate_and_lap("path")
    first_direct, direct = _first_gate_and_lap("direct")
    assert path["completed"] and direct["completed"] and not direct["crashed"]
    assert first_direct < first_path - 0.3
    assert direct["lap_time_s"] < path["lap_time_s"] - 0.3


@pytest.mark.parametrize("num_envs", [None, 4])
def test_demonstrations_hold_observations_and_clean_teacher_labels(num_envs):
    params = WarmStartParams(frames=60, action_noise=0.05)
    demos = collect_demonstrations(EnvFactory(CFG, num_envs=num_envs), params, ["state"], frames=60, seed=0, workers=1)
    assert demos.shape == (60,) and demos["state"].shape == (60, 25)
    labels = demos[TEACHER_KEY]
    assert labels.shape == (60, 4) and bool((labels.abs() <= 1).all())
    assert float(labels[:, 0].mean()) > 0.3  # the gates are straight ahead: the teacher flies forwards


def test_two_workers_report_their_frames_while_they_collect():
    """The warm start's progress bar counts frames across the spawned workers (a shared counter, read ~1/s)."""
    seen = []
    params = WarmStartParams(frames=3000, action_noise=0.05)
    demos = collect_demonstrations(EnvFactory(CFG, num_envs=4), params, ["state"], frames=3000, seed=0, workers=2,
                                   on_frames=seen.append)
    assert demos.shape == (3000,)
    assert seen == sorted(seen) and 0 < seen[-1] <= 3000 + 2 * 4  # a batch may overshoot its worker's share


@pytest.mark.parametrize("num_envs", [None, 8])
def test_dagger_student_flies_through_both_gates(num_envs):
    """One env, or a batch of 8 races with one teacher each (a finished race resets alone)."""
    torch.manual_seed(0)
    actor, _ = make_actor_critic(25, ModelParams(use_features=False))
    params = WarmStartParams(frames=1600, rounds=2, epochs=25)
    rounds = dagger(EnvFactory(CFG, num_envs=num_envs), actor, params, "tanh_normal", seed=0, workers=1)
    assert [r["flown_by"] for r in rounds] == ["teacher", "student"] and rounds[-1]["frames"] == 1600
    assert all(math.isfinite(r["mse"]) for r in rounds)
    env = GateRaceEnv(**CFG)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
                action = actor(TensorDict({"state": torch.as_tensor(obs["state"])}, []))["action"].numpy()
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
        assert info["gates_passed"] == 2 and not info["crashed"], info


def test_bad_warm_start_values_are_refused():
    with pytest.raises(ValueError, match="algo.warm_start needs"):
        WarmStartParams(rounds=0)
    with pytest.raises(ValueError, match="algo.warm_start needs"):
        WarmStartParams(teacher_speed=-1.0)
    with pytest.raises(ValueError, match="tracking must be one of"):
        BaselinePolicy(GateRaceEnv(**CFG), tracking="clock")
