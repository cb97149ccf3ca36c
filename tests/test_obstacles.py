"""Obstacles only the LiDAR sees (``obstacles=none|static|dynamic``): layouts, physics, sensing, the planner."""

import math

import numpy as np
import pytest
import yaml

from uav_torchrl.envs.baseline import BaselinePolicy
from uav_torchrl.envs.batch import GateRaceBatch
from uav_torchrl.envs.config import CONF_DIR, TrackSource
from uav_torchrl.envs.gate_race import GateRaceEnv
from uav_torchrl.params import build, to_dict
from uav_torchrl.sim.lidar import LABEL_OBSTACLE
from uav_torchrl.sim.obstacles import Obstacle, ObstacleParams, draw_layout, footprint_distance

JITTER = {"start_jitter": {"position_m": 0.5, "yaw_deg": 10.0}, "gate_jitter": {"position_m": 0.3}}


def _layouts(kind, track, seeds):
    params = build(ObstacleParams, {"kind": kind}, "obstacles")
    source = TrackSource(track)
    for seed in seeds:
        rng = np.random.default_rng(seed)
        t = source.track(rng)
        yield t, draw_layout(t, params, rng)


def _same(a: tuple[Obstacle, ...], b: tuple[Obstacle, ...]) -> bool:
    return len(a) == len(b) and all(x.shape == y.shape and np.array_equal(x.centre, y.centre)
                                    and np.array_equal(x.half_extents, y.half_extents) and x.phase == y.phase
                                    for x, y in zip(a, b))


def test_layouts_are_reproducible_from_the_env_seed_and_none_draws_nothing():
    env = GateRaceEnv(env=JITTER, obstacles={"kind": "static"}, rival={"enabled": False})
    env.reset(seed=3)
    first = env.obstacles
    env.reset(seed=4)
    assert not _same(first, env.obstacles)
    env.reset(seed=3)
    assert _same(first, env.obstacles) and len(first) == 4
    plain = GateRaceEnv(env=JITTER, rival={"enabled": False})
    obs, _ = plain.reset(seed=3)
    assert plain.obstacles == ()
    # the obstacles come after the spawn's draws: the same seed spawns the same state, only the LiDAR differs
    with_obstacles, _ = env.reset(seed=3)
    np.testing.assert_array_equal(with_obstacles["state"], obs["state"])
    assert with_obstacles["state"].shape == obs["state"].shape  # never in the state vector


@pytest.mark.parametrize("kind", ["static", "dynamic", "mixed"])
@pytest.mark.parametrize("track", ["soccer_easy", "soccer_medium", "random"])
def test_obstacles_block_legs_and_stay_clear_of_every_gate(kind, track):
    params = build(ObstacleParams, {"kind": kind}, "obstacles")
    moving = []
    for t, layout in _layouts(kind, track, range(30)):
        assert layout, "every layout of these tracks has obstacles"
        for ob in layout:
            moving.append(ob.moves)
            assert footprint_distance(t.centres, ob).min() >= params.gate_clearance_m
            # the obstacle (or its sweep) crosses the straight line of one leg
            legs = [(a.centre, b.centre) for a, b in zip(t.gates, t.gates[1:] + t.gates[:1])]
            along = np.linspace(0, 1, 101)[:, None]
            crossed = [footprint_distance(a + along * (b - a), ob).min() < 0 for a, b in legs]
            assert any(crossed)
            if not ob.moves:
                a, b = legs[crossed.index(True)]
                frac = np.dot(ob.centre[:2] - a[:2], (b - a)[:2]) / np.dot((b - a)[:2], (b - a)[:2])
                line_z = a[2] + frac * (b[2] - a[2])
                assert 2 * ob.half_extents[2] > line_z + 0.95  # taller than the line it blocks
            else:
                speed = ob.amplitude * (2 * math.pi if ob.motion == "periodic" else 4.0) / ob.period
                assert speed <= params.max_speed + 1e-9
    share = {"static": 0.0, "dynamic": 1.0, "mixed": params.moving_fraction}[kind]
    assert abs(np.mean(moving) - share) < 0.15, f"{np.mean(moving):.2f} of the obstacles move"


def test_the_lidar_sees_an_obstacle_as_its_own_class_and_hitting_it_ends_the_episode_as_obstacle():
    track = {"name": "line", "start": {"x": 0.0, "y": 0.0, "z": 2.0, "yaw_deg": 0.0},
             "gates": [{"x": 20.0, "y": 0.0, "z": 2.0, "yaw_deg": 0.0, "size": 1.6},
                       {"x": 40.0, "y": 0.0, "z": 2.0, "yaw_deg": 0.0, "size": 1.6}]}
    lidar = {"channels": 1, "rays_per_channel": 1, "vertical_fov_deg": [0.0, 0.0], "noise": {"enabled": False}}
    env = GateRaceEnv(env={}, track=track, lidar=lidar, rival={"enabled": False})
    env.reset(seed=0)
    pillar = Obstacle("pillar", np.array([6.0, 0.0, 2.5]), np.array([0.5, 0.5, 2.5]), 0.0, np.zeros(3))
    env.world.set_obstacles((pillar,))
    dist, labels, _ = env.world.cast()
    assert labels[0] == LABEL_OBSTACLE and dist[0] == pytest.approx(6.0 - 0.5, abs=1e-3)
    for _ in range(60):
        _, _, terminated, _, info = env.step(np.array([0.5, 0.0, 0.0, 0.0], np.float32))
        if terminated:
            break
    assert terminated and info["crashed"] and info["crash_cause"] == "obstacle"
    assert np.asarray(info["position"])[0] < 6.0


def test_a_moving_obstacle_is_where_its_motion_says_and_the_batch_equals_single_envs():
    env = GateRaceEnv(env=JITTER, obstacles={"kind": "dynamic"}, rival={"enabled": False})
    env.reset(seed=1)
    policy = BaselinePolicy(env)
    policy.reset()
    start = env.obstacle_positions()
    for _ in range(20):
        env.step(policy())
    moved = env.obstacle_positions()
    assert np.abs(moved - start).max() > 0.5
    np.testing.assert_allclose(moved, [ob.position(env.t) for ob in env.obstacles], atol=1e-9)
    import pybullet as pb

    body = env.world.world.obstacle_ids[0][0]
    placed = np.asarray(pb.getBasePositionAndOrientation(body, physicsClientId=env.world.client)[0])
    np.testing.assert_allclose(placed, moved[0], atol=1e-6)

    batch = GateRaceBatch(2, env=JITTER, obstacles={"kind": "dynamic"}, rival={"enabled": False})
    batch.reset(seed=5)
    singles = [GateRaceEnv(env=JITTER, obstacles={"kind": "dynamic"}, rival={"enabled": False}) for _ in range(2)]
    for i, single in enumerate(singles):
        single.reset(seed=5 + i)
        assert _same(single.obstacles, batch.envs[i].obstacles)
    action = np.array([0.4, 0.0, 0.05, 0.1], np.float32)
    for _ in range(30):
        out = batch.step(np.stack([action, action]))
        for i, single in enumerate(singles):
            obs, *_ = single.step(action)
            np.testing.assert_allclose(out[i][0]["state"], obs["state"], atol=1e-5)
            np.testing.assert_allclose(batch.envs[i].obstacle_positions(), single.obstacle_positions(), atol=1e-9)


@pytest.mark.parametrize("kind", ["static", "dynamic"])
def test_the_obstacle_aware_planner_laps_every_layout_without_collision(kind):
    """The baseline planner flying the agent (rival off) and the rival itself (the agent hovering at its
    start) fly around each episode's obstacles: the agent laps, the rival finishes its first lap."""
    agent_env = GateRaceEnv(env=JITTER, obstacles={"kind": kind}, rival={"enabled": False})
    policy = BaselinePolicy(agent_env)
    for seed in range(3):
        agent_env.reset(seed=seed)
        policy.reset()
        done = False
        while not done:
            _, _, terminated, truncated, info = agent_env.step(policy())
            done = terminated or truncated
        assert info["completed"] and not info["crashed"], (seed, info["crash_cause"])
    rival_env = GateRaceEnv(env={**JITTER, "time_limit_s": 40.0}, obstacles={"kind": kind})
    for seed in range(3):
        rival_env.reset(seed=seed)
        while "rival_lap_time_s" not in (info := rival_env.step(np.zeros(4, np.float32))[4]):
            assert info["sim_time_s"] < 40.0 and rival_env.world.active[1], seed
        assert rival_env.rival.progress.gates_passed >= 12


def test_the_obstacles_group_yaml_equals_the_code_defaults_and_bad_values_are_refused():
    static = yaml.safe_load((CONF_DIR / "obstacles" / "static.yaml").read_text())
    defaults = to_dict(ObstacleParams())
    assert {**static["obstacles"], "kind": "none"} == yaml.safe_load(yaml.safe_dump(defaults))
    assert static["env"]["world"]["wind"]["enabled"] is True  # gusts on in the obstacle tasks
    with pytest.raises(ValueError, match="obstacles.kind must be one of .*'none', 'static', 'dynamic', 'mixed'.*got 'moving'"):
        build(ObstacleParams, {"kind": "moving"}, "obstacles")
    with pytest.raises(ValueError, match=r"obstacles.shapes must be a non-empty list of .*got \['cone'\]"):
        build(ObstacleParams, {"shapes": ["cone"]}, "obstacles")


def test_uav_eval_of_the_planner_with_dynamic_obstacles_records_and_replays_them(tmp_path):
    """The CLI takes the group: the planner laps among dynamic obstacles, the recording holds the layout and
    the moving bodies, uav-replay draws them, and the top-down plots are written."""
    from uav_torchrl.cli.replay import main as replay_main
    from uav_torchrl.recording.mcap_reader import read_episode

    from .cli_in_process import eval_in_process, run_main

    run = tmp_path / "eval"
    summary = eval_in_process("checkpoint=baseline", "episodes=1", "record=true", "obstacles=dynamic", f"hydra.run.dir={run}")
    assert summary["completion_rate"] == 1.0 and summary["collisions_by_cause"]["obstacle"] == 0
    assert (run / "topdown.png").stat().st_size > 0
    ep = read_episode(run / "episodes" / "ep_0.mcap")
    assert len(ep["obstacles"]) == 4 and all(o["shape"] == "sphere" for o in ep["obstacles"])
    assert ep["topics"]["/obstacles"] > 100  # the layout at t0, then the moving bodies at every step
    assert ep["config"]["obstacles"]["kind"] == "dynamic" and ep["config"]["env"]["world"]["wind"]["enabled"]
    code, err = run_main(replay_main, f"path={run / 'episodes' / 'ep_0.mcap'}", f"hydra.run.dir={tmp_path / 'replay'}")
    assert code == 0, err
    assert (tmp_path / "replay" / "replay_topdown.png").stat().st_size > 0



def test_the_obstacle_chain_keeps_the_obstacles_points_that_the_full_chain_drops():
    """transforms=obstacles: the segmentation net with an obstacle class keeps a pillar's returns in front
    of the drone and calls them obstacle; the shipped three-class net (transforms=full) has no such class
    and takes most of them for a gate."""
    import torch
    from omegaconf import OmegaConf
    from tensordict import TensorDict
    from torchrl.envs import Compose

    from uav_torchrl.envs.pipeline import build_pipeline, shipped_weights_read

    env = GateRaceEnv(env={}, rival={"enabled": False}, lidar={"noise": {"enabled": False}})
    env.reset(seed=0)
    x, y, z, _ = env.track.start
    pillar = Obstacle("pillar", np.array([x + 6.0, y, 2.0]), np.array([0.6, 0.6, 2.0]), 0.0, np.zeros(3))
    env.world.set_obstacles((pillar,))
    obs, _, _, _, info = env.step(np.zeros(4, np.float32))
    assert (info["truth_labels"] == LABEL_OBSTACLE).sum() > 20
    pillar_body = np.array([6.0, 0.0])  # the drone faces +x from the start, hovering near it
    kept = {}
    for name in ("full", "obstacles"):
        spec = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "transforms" / f"{name}.yaml"))["transforms"]
        td = TensorDict({"lidar": {"points": torch.from_numpy(obs["lidar"]["points"]),
                                   "mask": torch.from_numpy(obs["lidar"]["mask"].astype(bool))}}, [])
        out = Compose(*build_pipeline(spec))(td)
        points, keep = out["lidar", "points_dn"].numpy(), out["lidar", "keep"].numpy()
        labels = out["lidar", "labels"].numpy()
        near = (np.linalg.norm(points[:, :2] - pillar_body, axis=1) < 1.5) & out["lidar", "mask_ds"].numpy()
        kept[name] = {"near": int(near.sum()), "kept": int((near & keep).sum()),
                      "obstacle": int((near & (labels == 3)).sum()), "gate": int((near & (labels == 1)).sum())}
    assert shipped_weights_read(spec) == {"denoise.pt", "segment_obstacles.pt"}
    seen = kept["obstacles"]
    assert seen["near"] > 10 and seen["kept"] >= 0.8 * seen["near"] and seen["obstacle"] >= 0.8 * seen["near"], kept
    assert kept["full"]["gate"] >= 0.5 * kept["full"]["near"], kept


def test_the_shipped_obstacle_policy_laps_an_unseen_static_layout_through_its_point_cloud(tmp_path):
    """checkpoints/ppo_pointnet_obstacles.pt: its config names the obstacle group and the sector input; on the
    first layout of its evaluation (seed 100000, jitter as there) it laps, ahead of the detouring rival."""
    from pathlib import Path

    from uav_torchrl.algo.checkpoint import load_checkpoint

    from .cli_in_process import eval_in_process

    ckpt = Path(__file__).resolve().parents[1] / "checkpoints" / "ppo_pointnet_obstacles.pt"
    config = load_checkpoint(ckpt)["config"]
    assert config["obstacles"]["kind"] == "static" and config["model"]["sectors"] == 9
    assert [t["name"] for t in config["transforms"]][-1] == "ObstacleSectors"
    episode = eval_in_process(f"checkpoint={ckpt}", "obstacles=static", "episodes=1", "seed=100000",
                              "env.start_jitter.position_m=0.5", "env.start_jitter.yaw_deg=10",
                              "env.gate_jitter.position_m=0.3", "plot=false",
                              f"hydra.run.dir={tmp_path / 'eval'}")["per_episode"][0]
    assert episode["completed"] and not episode["crashed"], episode
    assert episode["lap_time_s"] < episode["rival_lap_time_s"]
