"""Imitation probe: the warm start of ``uav-train`` alone (``algo.warm_start``, DAgger or DART), then a
deterministic evaluation of the fitted student on 8 episodes from the start (seeds 100000-100007).

    python docs/results/obstacles_imitation_probes/probe.py OUT_JSON [uav-train overrides...]

Writes the rounds' fit losses and the evaluation to OUT_JSON and prints them.
"""

import json
import sys
import time

import torch
from hydra import compose, initialize_config_dir

from uav_torchrl.algo.imitation import dagger
from uav_torchrl.algo.evaluate import run_torchrl_rounds, summarize
from uav_torchrl.cli.app import CONFIG_PATH
from uav_torchrl.cli.schema import validate
from uav_torchrl.cli.train_schema import TrainConfig, register
from uav_torchrl.envs.torchrl_env import EnvFactory
from uav_torchrl.models.encoder import policy_pipeline
from uav_torchrl.models.policy import make_actor_critic
from uav_torchrl.params import to_dict


def main() -> None:
    register()
    out_path, overrides = sys.argv[1], sys.argv[2:]
    with initialize_config_dir(config_dir=CONFIG_PATH, version_base=None):
        params = validate(compose("train", overrides=overrides), TrainConfig)
    config = to_dict(params)
    pipeline = policy_pipeline(config.get("transforms"), params.model)
    make_env = EnvFactory(config, pipeline=pipeline, num_envs=params.collector.num_envs)
    torch.manual_seed(params.seed)
    probe = make_env()
    state_dim = probe.observation_spec["state"].shape[-1]
    probe.close()
    actor, _ = make_actor_critic(state_dim, params.model)
    start = time.time()
    rounds = dagger(make_env, actor, params.algo.warm_start, params.model.distribution, seed=params.seed, workers=2)
    eval_config = {**config, "env": {**config["env"], "spawn": "start", "time_limit_s": 300.0}}
    env = EnvFactory(eval_config, pipeline=pipeline, num_envs=8)()
    results = [r for flown in run_torchrl_rounds(env, actor, 8, 100000) for r in flown]
    env.close()
    summary = summarize(results, checkpoint="", seed=100000, baseline_is_self=False)
    evaluation = {k: summary[k] for k in ("completion_rate", "gates_passed_mean", "collision_rate",
                                          "collisions_by_cause", "lap_time_median_s")}
    out = {"overrides": overrides, "rounds": rounds, "eval8": evaluation, "seconds": round(time.time() - start)}
    print(json.dumps(out))
    with open(out_path, "w") as f:
        f.write(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
