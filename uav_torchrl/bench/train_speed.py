"""Training speed: collector frames/s with the policy (and a transform pipeline) against the bare env in
the same run, and PPO update samples/s (loss + backward + Adam step over minibatches)."""

from __future__ import annotations

import time

import torch
from torchrl.collectors import Collector
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from ..envs.torchrl_env import EnvFactory
from ..models.config import EncoderParams, ModelParams
from ..models.encoder import policy_pipeline, trains_encoder
from ..models.policy import make_actor_critic
from .env_speed import median_time


def untrained_actor(make_env):
    """A fresh actor for the env ``make_env`` builds: the PointNet-features policy where its pipeline gives
    ``("lidar", "features")``, else the state-only MLP."""
    probe = make_env()
    use_features = ("lidar", "features") in probe.observation_spec.keys(True)
    feature_dim = probe.observation_spec["lidar", "features"].shape[-1] if use_features else 256
    state_dim = probe.observation_spec["state"].shape[-1]
    probe.close()
    return make_actor_critic(state_dim, ModelParams(use_features=use_features, feature_dim=feature_dim))[0]


def _collector_fps(make_env, policy, frames: int, repeats: int) -> float:
    collector = Collector(make_env, policy, frames_per_batch=frames, total_frames=-1, auto_register_policy_transforms=False)
    it = iter(collector)
    next(it)  # warm-up batch (env construction, first resets)
    seconds = median_time(lambda: next(it), repeats)
    collector.shutdown()
    return frames / seconds


def bench_training(cfg: dict, pipelines: dict[str, list], frames: int = 1024, repeats: int = 3) -> list[dict]:
    """Rows: collector frames/s per pipeline (state-only MLP policy on top), and PPO samples/s."""
    rows = []
    bare = EnvFactory(cfg)
    bare_fps = _collector_fps(bare, None, frames, repeats)  # random actions, no policy
    rows.append({"name": "collector, bare env (random actions)", "median": bare_fps, "unit": "frames/s", "notes": "sync Collector"})
    for name, pipeline in pipelines.items():
        make_env = EnvFactory(cfg, pipeline=pipeline)
        fps = _collector_fps(make_env, untrained_actor(make_env), frames, repeats)
        rows.append({"name": f"collector, {name} + policy", "median": fps, "unit": "frames/s",
                     "notes": f"{bare_fps / fps:.2f}x the bare env's time per frame"})
    rows += _ppo_update_rows(EnvFactory(cfg), {"state-only MLP 2x256": ModelParams(use_features=False)}, frames, repeats)
    chain = pipelines.get("transforms chain")
    if chain:
        frozen = ModelParams(use_features=True)
        tuned = ModelParams(use_features=True, encoder=EncoderParams(freeze=False))
        rows += _ppo_update_rows(EnvFactory(cfg, pipeline=policy_pipeline(chain, frozen)),
                                 {"PointNet frozen (features stored per frame)": frozen,
                                  "PointNet fine-tuned end to end": tuned}, frames, repeats)
    return rows


def _ppo_update_rows(make_env, models: dict[str, ModelParams], frames: int, repeats: int) -> list[dict]:
    """PPO update and GAE samples/s of each model on one batch collected from ``make_env``."""
    env = make_env()
    state_dim = env.observation_spec["state"].shape[-1]
    first = next(iter(models.values()))
    with torch.no_grad():
        batch = env.rollout(frames, make_actor_critic(state_dim, first)[0], break_when_any_done=False)
    env.close()
    rows = []
    minibatch = 256
    for name, params in models.items():
        actor, critic = make_actor_critic(state_dim, params)
        data = batch.clone()
        loss_module = ClipPPOLoss(actor_network=actor, critic_network=critic, clip_epsilon=0.2, entropy_coeff=0.0,
                                  critic_coeff=0.5, normalize_advantage=True)
        with torch.no_grad():
            GAE(gamma=0.99, lmbda=0.95, value_network=critic, deactivate_vmap=trains_encoder(params))(data)
        opt = torch.optim.Adam(loss_module.parameters(), lr=3e-4)

        def epoch() -> None:
            for idx in torch.randperm(frames).split(minibatch):
                out = loss_module(data[idx])
                loss = out["loss_objective"] + out["loss_critic"]
                opt.zero_grad()
                loss.backward()
                opt.step()

        seconds = median_time(epoch, repeats)
        start = time.perf_counter()
        with torch.no_grad():
            GAE(gamma=0.99, lmbda=0.95, value_network=critic, deactivate_vmap=trains_encoder(params))(data)
        gae_s = time.perf_counter() - start
        rows += [
            {"name": f"PPO update, {name}", "median": frames / seconds, "unit": "samples/s",
             "notes": f"minibatch {minibatch}, loss + backward + Adam"},
            {"name": f"GAE over a batch, {name}", "median": frames / gae_s, "unit": "samples/s",
             "notes": "critic forward + GAE"},
        ]
    return rows
