"""GateRaceEnv as a Gymnasium env: API checks, determinism, bad actions, episode rules, rewards."""

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uav_torchrl
from uav_torchrl.envs.baseline import BaselinePolicy

from .conftest import fly, make_env, straight_track


def test_registered_id_and_gymnasium_check_env():
    env = gymnasium.make(uav_torchrl.ENV_ID)  # defaults: soccer_easy, noisy LiDAR, rival
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert obs["lidar"]["points"].shape == (768, 3) and obs["lidar"]["points"].dtype == np.float32
    assert obs["state"].shape == (25,)
    env.close()


def rollout(env, seed, steps=60):
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        out.append((obs["state"].copy(), obs["lidar"]["points"].copy(), reward))
        if term or trunc:
            break
    return out


def test_same_seed_same_trajectory():
    a = rollout(make_env(rival=True), seed=3)
    b = rollout(make_env(rival=True), seed=3)
    assert len(a) == len(b)
    for (sa, pa, ra), (sb, pb, rb) in zip(a, b):
        np.testing.assert_array_equal(sa, sb)
        np.testing.assert_array_equal(pa, pb)
        assert ra == rb
    c = rollout(make_env(rival=True), seed=4)
    assert not np.array_equal(a[5][1], c[5][1])  # another seed: other LiDAR noise


def test_non_finite_action_raises_and_out_of_range_is_clipped():
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0, 0, 0], np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
    env_a, env_b = make_env(noise=False), make_env(noise=False)
    env_a.reset(seed=1)
    env_b.reset(seed=1)
    oa = env_a.step(np.array([5.0, 0, 3.0, -9.0], np.float32))[0]
    ob = env_b.step(np.array([1.0, 0, 1.0, -1.0], np.float32))[0]
    np.testing.assert_array_equal(oa["state"][:9], ob["state"][:9])


def test_reward_is_the_sum_of_its_named_terms_and_sums_accumulate():
    env = make_env(rival=False)
    env.reset(seed=0)
    policy = BaselinePolicy(env)
    policy.reset()
    total = 0.0
    for _ in range(100):
        _, reward, term, trunc, info = env.step(policy())
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        total += reward
    assert sum(info["reward_sums"].values()) == pytest.approx(total)
    assert info["reward_sums"]["progress"] > 10  # the baseline flies towards its gates


def test_baseline_lap_terminates_with_lap_time():
    env = make_env(rival=False)
    env.reset(seed=0)
    policy = BaselinePolicy(env)
    policy.reset()
    laps = []
    for _ in range(2000):
        _, _, term, trunc, info = env.step(policy())
        if "lap_time_s" in info:
            laps.append(info["lap_time_s"])
        if term or trunc:
            break
    assert term and not info["crashed"] and info["gates_passed"] == 12
    assert len(laps) == 1 and 10 < laps[0] < 30


def test_step_limit_truncates_and_distance_terminates():
    env = make_env(straight_track(), max_steps=10)
    env.reset(seed=0)
    _, term, trunc = fly(env, [0, 0, 0, 0], steps=20)
    assert trunc and not term
    env = make_env(straight_track(), max_distance=12.0)
    env.reset(seed=0)
    infos, term, trunc = fly(env, [-0.3, 0, 0, 0], steps=60)  # fly away from gate 0 (10 m ahead)
    assert term and infos[-1]["lost"] and not infos[-1]["crashed"]
    assert infos[-1]["reward_terms"]["lost"] < 0


def test_random_segment_spawn_starts_between_gates():
    env = make_env(spawn="random_segment")
    seen = set()
    for seed in range(8):
        _, info = env.reset(seed=seed)
        k = info["next_gate"]
        seen.add(k)
        prev, nxt = env.track.gates[k - 1].centre, env.track.gates[k].centre
        pos = info["position"]
        assert np.linalg.norm(pos - prev) + np.linalg.norm(pos - nxt) == pytest.approx(np.linalg.norm(nxt - prev), rel=1e-3)
    assert len(seen) > 3


def test_mixed_spawn_takes_off_from_the_start_or_starts_mid_track():
    env = make_env(spawn="mixed")
    start = np.asarray(env.track.start[:3])
    kinds = []
    for seed in range(12):
        _, info = env.reset(seed=seed)
        at_start = np.allclose(info["position"], start, atol=1e-6) and info["next_gate"] == 0
        kinds.append(at_start)
    assert any(kinds) and not all(kinds), kinds


def test_gate_and_start_jitter_stay_in_bounds():
    env = make_env(gate_jitter={"position_m": 0.3, "yaw_deg": 5.0}, start_jitter={"position_m": 0.5, "yaw_deg": 10.0})
    env.reset(seed=0)
    nominal = env.tracks.fixed
    moved = False
    for seed in range(3):
        _, info = env.reset(seed=seed)
        for g, g0 in zip(env.track.gates, nominal.gates):
            assert abs(g.x - g0.x) <= 0.3 and abs(g.y - g0.y) <= 0.3 and abs(g.yaw_deg - g0.yaw_deg) <= 5.0
            moved |= g.x != g0.x
        sx, sy = nominal.start[:2]
        assert abs(info["position"][0] - sx) <= 0.5 and abs(info["position"][1] - sy) <= 0.5
    assert moved


def test_heading_frame_state_is_the_world_turned_by_the_yaw_and_the_body_frame_state_is_unchanged():
    action = np.array([0.8, 0.2, 0.1, 0.3], np.float32)  # accelerating, climbing and turning: the body tilts
    states = {}
    for frame in ("body", "heading"):
        env = make_env(spawn="random_segment", state_frame=frame)
        obs, _ = env.reset(seed=3)
        for _ in range(20):
            obs, *_ = env.step(action)
        states[frame] = obs["state"]
        s = env.agent_state()
        rot = np.asarray(s.rot).reshape(3, 3)
        gate = env.track.gates[env.progress.next_gate]
        c, si = math.cos(s.yaw), math.sin(s.yaw)
        to_heading = np.array([[c, si, 0.0], [-si, c, 0.0], [0.0, 0.0, 1.0]])  # world -> heading frame
        frame_of = {"body": rot.T, "heading": to_heading}[frame]
        np.testing.assert_allclose(obs["state"][0:3], frame_of @ np.asarray(s.vel), atol=1e-4)
        np.testing.assert_allclose(obs["state"][13:16], frame_of @ (gate.centre - np.asarray(s.pos)), atol=1e-4)
        np.testing.assert_allclose(obs["state"][16:19], frame_of @ gate.normal, atol=1e-5)
        up = {"body": -rot[2], "heading": to_heading @ rot[:, 2]}[frame]  # gravity in the body / thrust axis
        np.testing.assert_allclose(obs["state"][3:6], up, atol=1e-5)
        assert np.linalg.norm(up[:2]) > 0.1  # the body is tilted: the frames differ
    np.testing.assert_array_equal(states["body"][6:13], states["heading"][6:13])  # rates and last action
    assert not np.allclose(states["body"][13:16], states["heading"][13:16], atol=1e-2)


def test_gate_scales_draw_a_size_per_episode_and_a_scaled_gate_lets_an_offset_drone_through():
    # a straight line 0.9 m to the side of the gates' centres: into the bar of a 1.6 m gate, through a 3.2 m one
    track = straight_track(start=(0.0, 0.9, 2.0, 0.0))
    outcomes = {}
    for scales in ([1.0], [2.0]):
        env = make_env(track, noise=False, gate_scales=scales)
        env.reset(seed=0)
        infos, terminated, _ = fly(env, np.array([0.4, 0.0, 0.0, 0.0], np.float32), 80)
        outcomes[scales[0]] = (infos[-1]["crash_cause"], infos[-1]["gates_passed"], env.track.gates[0].size)
    assert outcomes[1.0] == ("gate", 0, 1.6)
    assert outcomes[2.0][1] >= 1 and outcomes[2.0][0] == "" and outcomes[2.0][2] == pytest.approx(3.2)
    env = make_env(track, gate_scales=[1.0, 1.5])
    sizes = {(env.reset(seed=s), env.track.gates[0].size)[1] for s in range(12)}
    assert sorted(round(s, 6) for s in sizes) == [1.6, 2.4]
