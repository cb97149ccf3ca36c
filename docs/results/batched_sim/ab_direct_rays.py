"""Interleaved A/B: the N=16 collector (full chain + PointNet policy) with the hits read through the C API vs
rayTestBatch's tuples, alternating batches in one process."""
import sys, time, os, statistics, torch
from hydra import compose, initialize_config_dir
from uav_torchrl.cli.app import CONFIG_PATH
from uav_torchrl.cli.schema import BenchConfig, validate
from uav_torchrl.params import to_dict
from uav_torchrl.envs.torchrl_env import env_sections, EnvFactory
from uav_torchrl.bench.train_speed import untrained_actor
from uav_torchrl.sim import pybullet_rays
from torchrl.collectors import Collector
torch.set_num_threads(1)
hz, n, reps = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
with initialize_config_dir(config_dir=os.path.abspath(CONFIG_PATH), version_base=None):
    cfg = compose("bench", overrides=["transforms=full", f"lidar.rate_hz={hz}"])
params = validate(cfg, BenchConfig)
env_cfg = env_sections(to_dict(params))
make_env = EnvFactory(env_cfg, pipeline=params.transforms, num_envs=None if n == 1 else n)
c = Collector(make_env, untrained_actor(make_env), frames_per_batch=1024, total_frames=-1, auto_register_policy_transforms=False)
it = iter(c); next(it)
a, b = [], []
for _ in range(reps):
    t = time.perf_counter(); next(it); a.append(1024 / (time.perf_counter() - t))
    with pybullet_rays.switched_off():
        t = time.perf_counter(); next(it); b.append(1024 / (time.perf_counter() - t))
ratios = [x / y for x, y in zip(a, b)]
print(f"hz={hz} n={n}: C API {statistics.median(a):.1f} fps, tuples {statistics.median(b):.1f} fps, paired ratio median {statistics.median(ratios):.3f} (range {min(ratios):.3f}-{max(ratios):.3f})")
c.shutdown()
