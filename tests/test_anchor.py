"""The PPO anchor (algo/anchor.py): the KL from a frozen copy of the policy, and what it does to the actor."""

import pytest
import torch
from tensordict import TensorDict

from uav_torchrl.algo.anchor import PolicyAnchor, mean_module
from uav_torchrl.models.config import ModelParams
from uav_torchrl.models.policy import gaussian_head, make_actor_critic


def state_only_actor(seed: int = 0):
    torch.manual_seed(seed)
    actor, _ = make_actor_critic(25, ModelParams(use_features=False))
    gaussian_head(actor).set_std(0.05)
    return actor


def test_the_anchor_is_the_kl_between_gaussians_of_the_actors_std():
    actor = state_only_actor()
    anchor = PolicyAnchor(actor, coeff=2.0)
    batch = TensorDict({"state": torch.randn(64, 25)}, [64])
    assert float(anchor.loss(actor, batch)) == pytest.approx(0.0, abs=1e-12)  # the reference is the actor now
    with torch.no_grad():  # move the mean: the loss is coeff * |d|^2 / (2 std^2), summed over the 4 dims
        mean_module(actor).module.head.net[-1].bias.add_(torch.tensor([0.01, -0.02, 0.0, 0.03]))
    ref = torch.distributions.Normal(anchor.reference(batch.clone())["loc"], 0.05)
    live = torch.distributions.Normal(mean_module(actor)(batch.clone())["loc"], 0.05)
    expected = 2.0 * torch.distributions.kl_divergence(ref, live).sum(-1).mean()
    torch.testing.assert_close(anchor.loss(actor, batch), expected)
    assert float(expected) == pytest.approx(2.0 * (0.01**2 + 0.02**2 + 0.03**2) / (2 * 0.05**2), rel=1e-4)


def test_the_anchor_pulls_only_the_live_actor_back_to_the_reference():
    reference, actor = state_only_actor(0), state_only_actor(1)  # two different policies
    with torch.no_grad():
        mean_module(actor).module.head.net[-1].bias.add_(0.2)
    anchor = PolicyAnchor(reference, coeff=1.0)
    frozen = {k: v.clone() for k, v in anchor.state_dict().items()}
    batch = TensorDict({"state": torch.randn(256, 25)}, [256])
    start = float(anchor.loss(actor, batch))
    assert start > 10.0
    opt = torch.optim.Adam(actor.parameters(), lr=1e-3)
    for _ in range(200):
        opt.zero_grad()
        anchor.loss(actor, batch).backward()
        opt.step()
    assert float(anchor.loss(actor, batch)) < 0.01 * start
    assert all(torch.equal(frozen[k], v) for k, v in anchor.state_dict().items())  # the reference never moves
    assert not any(p.requires_grad for p in anchor.reference.parameters())


def test_a_kept_reference_loads_and_a_bad_weight_is_refused():
    kept = PolicyAnchor(state_only_actor(0), coeff=1.0).state_dict()
    other = PolicyAnchor(state_only_actor(1), coeff=1.0, state=kept)
    batch = TensorDict({"state": torch.randn(8, 25)}, [8])
    assert float(other.loss(state_only_actor(0), batch)) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="weight > 0, got 0"):
        PolicyAnchor(state_only_actor(0), coeff=0.0)
