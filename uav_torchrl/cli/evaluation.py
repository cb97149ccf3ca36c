"""What ``uav-eval`` does once its config is checked: fly the episodes, write ``eval.json`` and the plot.

``evaluate(cfg, out_dir)`` takes an ``EvalConfig`` (``cli/schema.py``); ``cli/eval.py`` is the command line.
"""

from __future__ import annotations

import time
from pathlib import Path

import torch
from tqdm import tqdm

from ..algo.checkpoint import load_checked, policy_from_state, shipped_weights_digests
from ..algo.evaluate import run_episode, run_torchrl_episodes, run_torchrl_rounds, summarize
from ..analysis.plots import plot_topdown
from ..envs.baseline import BaselinePolicy
from ..envs.gate_race import GateRaceEnv
from ..envs.observation import LAYOUT_PARAMS
from ..envs.torchrl_env import EnvFactory
from ..files.atomic import atomic_write_json
from ..models.config import ModelParams
from ..models.encoder import policy_pipeline
from ..params import build, to_dict
from ..recording.episode_record import episode_summary, git_commit, record_gym_step, record_rollout
from ..recording.mcap_writer import EpisodeRecorder
from .schema import EvalConfig


def condition_notes(train_config: dict, env_config: dict) -> list[str]:
    """Where the evaluation's conditions differ from the training's (the LiDAR's rate, the obstacle task):
    a line each, said and left as asked, since which conditions to evaluate under is the user's choice."""
    notes = []
    trained_rate, asked_rate = (train_config.get("lidar") or {}).get("rate_hz"), env_config["lidar"].get("rate_hz")
    if trained_rate != asked_rate:
        notes.append(f"the checkpoint was trained with lidar.rate_hz={trained_rate}; evaluating with "
                     f"lidar.rate_hz={asked_rate} (pass lidar.rate_hz={trained_rate} to match)")
    trained_kind, asked_kind = (train_config.get("obstacles") or {}).get("kind", "none"), env_config["obstacles"]["kind"]
    if trained_kind != asked_kind:
        notes.append(f"the checkpoint was trained with obstacles={trained_kind}; evaluating with "
                     f"obstacles={asked_kind} (pass obstacles={trained_kind} to match)")
    return notes


def evaluate(cfg: EvalConfig, out_dir: Path) -> dict:
    """Run the evaluation described by ``cfg`` and write its artefacts into ``out_dir``."""
    is_baseline = cfg.checkpoint == "baseline"
    rival = to_dict(cfg.rival)
    if is_baseline:
        rival["enabled"] = rival["enabled"] and cfg.baseline.with_rival  # at the same limits: the same line
        env = GateRaceEnv(env=cfg.env, track=cfg.track, lidar=cfg.lidar, rival=rival, reward=cfg.reward,
                          obstacles=cfg.obstacles)
        policy = BaselinePolicy(env, cfg.baseline.planner(cfg.rival), tracking=cfg.baseline.tracking,
                                moving=cfg.baseline.moving)
        unwrapped = env  # the planner flies the Gymnasium env, one episode at a time
    else:
        weights = shipped_weights_digests()  # hashed once: checked against the checkpoint, then in eval.json
        state, weights_mismatch = load_checked(cfg.checkpoint, weights)
        actor, critic, train_config = policy_from_state(state)
        model = build(ModelParams, train_config["model"], "model")
        env_config = to_dict(cfg)
        for key, before in LAYOUT_PARAMS.items():  # the policy's input depends on them
            trained, asked = train_config.get("env", {}).get(key, before), env_config["env"][key]
            if asked != trained:
                print(f"uav-eval: the checkpoint was trained with env.{key}={trained}; evaluating with it (not {asked})")
                env_config["env"][key] = trained
        for note in condition_notes(train_config, env_config):
            print(f"uav-eval: {note}")
        batch = 1 if cfg.record else min(cfg.num_envs, cfg.episodes)  # a recording wraps one env
        env = EnvFactory(env_config, pipeline=policy_pipeline(train_config.get("transforms"), model),
                         num_envs=batch if batch > 1 else None)()
        unwrapped = env.base_env.races[0]
    bar_width = unwrapped.params.world.gate_bar_width
    commit = git_commit() if cfg.record else ""

    def episode(seed: int, index: int) -> list:
        """Episode ``index`` from ``seed``, one at a time: the planner's, or a recorded one."""
        if not cfg.record:
            return [run_episode(env, policy, seed)]
        meta = {"seed": seed, "episode": index, "checkpoint": cfg.checkpoint, "git_commit": commit, "config": to_dict(cfg)}
        with EpisodeRecorder(out_dir / "episodes" / f"ep_{index}.mcap", meta, bar_width=bar_width) as rec:
            if is_baseline:
                def on_step(info):
                    rec.set_track(unwrapped.track)
                    rec.set_obstacles(unwrapped.obstacles)
                    record_gym_step(rec, unwrapped, info)

                result = run_episode(env, policy, seed, on_step=on_step)
            else:
                quats = []
                grab = lambda: quats.append([tuple(s.quat) for s in (unwrapped.agent_state(), unwrapped.rival_state()) if s is not None])  # noqa: E731

                def on_rollout(td):
                    with torch.no_grad():
                        critic(td)  # the value estimate of every step goes into /rl/step
                    rec.set_track(unwrapped.track)
                    rec.set_obstacles(unwrapped.obstacles)
                    rivals = [q[1] for q in quats] if len(quats[0]) > 1 else None
                    record_rollout(rec, td, [q[0] for q in quats], rivals)

                result, = run_torchrl_episodes(env, actor, seed, on_step=grab, on_rollout=on_rollout)
            rec.summary = episode_summary(result)
        return [result]

    results = []
    frames, start = 0, time.perf_counter()
    bar = tqdm(total=cfg.episodes, desc="eval", unit="ep")
    if is_baseline or cfg.record:
        rounds = (episode(cfg.seed + i, i) for i in range(cfg.episodes))
    else:  # a checkpoint's episodes, num_envs at a time
        rounds = run_torchrl_rounds(env, actor, cfg.episodes, cfg.seed)
    for flown in rounds:
        results += flown
        frames += sum(r.steps for r in flown)
        done = sum(r.completed for r in results)
        bar.update(len(flown))
        bar.set_postfix(gates=flown[-1].gates_passed, laps=f"{done}/{len(results)}", fps=f"{frames / (time.perf_counter() - start):.0f}")
    bar.close()
    summary = summarize(results, cfg.checkpoint, cfg.seed, baseline_is_self=is_baseline and not rival["enabled"])
    track = unwrapped.track
    summary["track"] = track.name
    if not is_baseline:  # the shipped weights the chain read, against those it was trained with
        summary["weights_mismatch"] = weights_mismatch
        summary["weights"] = weights
    atomic_write_json(out_dir / "eval.json", summary)
    if cfg.plot:
        lap = summary["lap_time_median_s"]
        name = "baseline" if is_baseline else Path(cfg.checkpoint).name
        low, high = summary["completion_rate_ci95"]
        title = (f"{track.name}: {name}, {summary['completion_rate']:.0%} laps (95% CI {low:.0%}-{high:.0%})"
                 + (f", median lap {lap:.2f} s" if lap else ""))
        shown = [r for r in results if r.track == track]  # per-episode tracks: the last track's episodes
        plot_topdown(track, [r.path for r in shown], out_dir / "topdown.png", [r.rival_path for r in shown], title=title,
                     obstacles=shown[-1].obstacles)
    env.close()
    return summary
