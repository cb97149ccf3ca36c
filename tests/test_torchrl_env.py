"""The TorchRL side: the keys of docs/interfaces.md and dtypes, spec checks, info metrics, ParallelEnv workers."""

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from uav_torchrl.envs import make_torchrl_env
from uav_torchrl.envs.torchrl_env import make_parallel_env

CFG = {"track": "soccer_easy", "rival": {"enabled": True}}


@pytest.mark.parametrize("backend", ["native", "gym"])
def test_keys_dtypes_and_specs(backend):
    env = make_torchrl_env(CFG, truth=True, backend=backend)
    check_env_specs(env)
    td = env.rollout(20)
    assert td["lidar", "points"].shape == (20, 768, 3) and td["lidar", "points"].dtype == torch.float32
    assert td["lidar", "mask"].dtype == torch.bool
    assert td["state"].shape == (20, 25)
    assert td["next", "race", "gates_passed"].dtype == torch.int64
    assert td["next", "truth", "labels"].shape == (20, 768)
    assert torch.isnan(td["next", "race", "lap_time_s"]).all()  # no lap in 1 s
    terms = td["next", "reward_terms"]
    total = sum(terms[k] for k in terms.keys())
    torch.testing.assert_close(total.unsqueeze(-1), td["next", "reward"])
    assert td["next", "step_count"][-1].item() == 20
    env.close()


def test_parallel_env_with_two_workers():
    env = make_parallel_env(CFG, num_workers=2)
    try:
        td = env.rollout(5)
        assert td.batch_size == torch.Size([2, 5])
        assert td["next", "lidar", "mask"].dtype == torch.bool
        # different workers are seeded apart
        env.set_seed(0)
        td = env.rollout(3)
        assert not torch.equal(td["next", "lidar", "points"][0], td["next", "lidar", "points"][1])
    finally:
        env.close()
