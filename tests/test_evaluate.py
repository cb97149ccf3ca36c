"""Evaluation rollouts: a batch of N flies the episodes one env flies in turn, each from its own seed."""

from pathlib import Path

import numpy as np
import pytest
import torch

from uav_torchrl.algo.evaluate import run_torchrl_episodes, wilson_interval
from uav_torchrl.algo.rollout_stats import episode_stats, evaluate_policy
from uav_torchrl.envs.torchrl_env import EnvFactory
from uav_torchrl.models.config import ModelParams
from uav_torchrl.models.policy import make_actor_critic

DATA = Path(__file__).parent / "data"
CFG = {"env": {"track_file": str(DATA / "two_gates.yaml"), "time_limit_s": 3.0, "max_distance": 15.0,
               "start_jitter": {"position_m": 0.5, "yaw_deg": 10.0}}}


@pytest.fixture(scope="module")
def actor():
    torch.manual_seed(0)
    actor, _ = make_actor_critic(25, ModelParams(use_features=False))
    return actor


def test_a_batch_flies_the_episodes_one_env_flies_from_the_same_seeds(actor):
    one, batch = EnvFactory(CFG)(), EnvFactory(CFG, num_envs=3)()
    singles = [run_torchrl_episodes(one, actor, seed)[0] for seed in (7, 8)]
    batched = run_torchrl_episodes(batch, actor, 7, count=2)  # the third env flies, uncounted
    assert [r.seed for r in batched] == [7, 8]
    for a, b in zip(singles, batched):
        assert a.steps == b.steps and a.crashed == b.crashed and a.gates_passed == b.gates_passed
        # the same start and actions to float rounding (a batched matmul rounds differently): paths agree to 1 mm
        np.testing.assert_allclose(a.path, b.path, atol=1e-3)
        assert a.path.shape == (a.steps, 3) and np.isfinite(a.path).all()
    with pytest.raises(ValueError, match=r"count must be in \[1, 3\]"):
        run_torchrl_episodes(batch, actor, 0, count=4)
    one.close(), batch.close()


def test_the_periodic_evaluation_gives_the_same_summary_batched(actor):
    one, batch = EnvFactory(CFG)(), EnvFactory(CFG, num_envs=2)()
    a, b = evaluate_policy(one, actor, 3, seed=0), evaluate_policy(batch, actor, 3, seed=0)  # rounds of 2 and 1
    assert a.keys() == b.keys() and a["gates_passed_mean"] == b["gates_passed_mean"] and a["collision_rate"] == b["collision_rate"]
    assert a["return_mean"] == pytest.approx(b["return_mean"], rel=1e-3)
    one.close(), batch.close()


def test_training_episode_stats_count_crashed_lost_and_timed_out_episodes_apart():
    # climbing at full speed from the start: lost beyond 3 m of the first gate; hovering: the 1 s time limit
    climb = torch.tensor([0.0, 0.0, 1.0, 0.0])
    lost = EnvFactory({"env": {**CFG["env"], "max_distance": 3.0, "start_jitter": {}}})()
    rollout = lost.rollout(60, policy=lambda td: td.set("action", climb), break_when_any_done=True)
    stats = episode_stats(rollout)
    assert stats["train/episodes"] == 1 and stats["train/lost_rate"] == 1.0 and stats["train/crash_rate"] == 0.0
    timed = EnvFactory({"env": {**CFG["env"], "time_limit_s": 1.0, "start_jitter": {}}})()
    rollout = timed.rollout(60, policy=lambda td: td.set("action", torch.zeros(4)), break_when_any_done=True)
    stats = episode_stats(rollout)
    assert stats["train/episodes"] == 1 and stats["train/lost_rate"] == 0.0 and stats["train/crash_rate"] == 0.0
    assert rollout.shape[0] == 20  # 1 s at 20 Hz
    lost.close(), timed.close()


def test_wilson_intervals_match_the_textbook_values_and_reject_bad_counts():
    assert wilson_interval(10, 10) == (pytest.approx(0.7225, abs=1e-4), 1.0)
    assert wilson_interval(0, 10) == (0.0, pytest.approx(0.2775, abs=1e-4))
    low, high = wilson_interval(20, 50)  # 40%: 27.6-53.8%
    assert low == pytest.approx(0.2761, abs=1e-3) and high == pytest.approx(0.5382, abs=1e-3)
    assert wilson_interval(95, 100)[0] == pytest.approx(0.8883, abs=1e-3)  # 95/100 laps: the lower bound is 88.8%
    with pytest.raises(ValueError, match="successes=11, n=10"):
        wilson_interval(11, 10)


def test_uav_eval_says_where_its_conditions_differ_from_the_checkpoints_training():
    """The LiDAR's rate and the obstacle task are the evaluation's to choose: a note each, values kept."""
    from uav_torchrl.cli.evaluation import condition_notes

    trained = {"lidar": {"rate_hz": 10.0}, "obstacles": {"kind": "static"}}
    same = {"lidar": {"rate_hz": 10.0}, "obstacles": {"kind": "static"}}
    assert condition_notes(trained, same) == []
    asked = {"lidar": {"rate_hz": None}, "obstacles": {"kind": "none"}}
    notes = condition_notes(trained, asked)
    assert notes == ["the checkpoint was trained with lidar.rate_hz=10.0; evaluating with lidar.rate_hz=None "
                     "(pass lidar.rate_hz=10.0 to match)",
                     "the checkpoint was trained with obstacles=static; evaluating with obstacles=none "
                     "(pass obstacles=static to match)"]
    assert asked == {"lidar": {"rate_hz": None}, "obstacles": {"kind": "none"}}
    # a checkpoint from before the obstacle group trained without obstacles
    assert condition_notes({"lidar": {"rate_hz": None}}, {"lidar": {"rate_hz": None}, "obstacles": {"kind": "dynamic"}}) == [
        "the checkpoint was trained with obstacles=none; evaluating with obstacles=dynamic (pass obstacles=none to match)"]
