"""One-env sync collector, full chain + PointNet heads policy, at the code of the working directory
(the issue's baseline row, as uav-bench parts=[train] measured it at ecb4f4a)."""
import json, sys, torch, yaml
torch.set_num_threads(1)
from uav_torchrl.bench.train_speed import _collector_fps
from uav_torchrl.envs.torchrl_env import EnvFactory
from uav_torchrl.models.config import ModelParams
from uav_torchrl.models.policy import make_actor_critic
chain = yaml.safe_load(open("uav_torchrl/conf/transforms/full.yaml" if __import__("os").path.exists("uav_torchrl/conf/transforms/full.yaml") else "conf/transforms/full.yaml"))["transforms"]
make_env = EnvFactory({}, pipeline=chain)
probe = make_env()
fd = probe.observation_spec["lidar", "features"].shape[-1]
sd = probe.observation_spec["state"].shape[-1]
probe.close()
actor, _ = make_actor_critic(sd, ModelParams(use_features=True, feature_dim=fd))
print(json.dumps({"fps": _collector_fps(make_env, actor, 1024, int(sys.argv[1]))}))
