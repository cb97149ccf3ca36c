"""A KL anchor for PPO after imitation: keep the actor's Gaussian near the policy PPO started from.

PPO with a small exploration std undid fast imitated students (docs/lap_time.md): the noisy training
episodes crash, and the updates that follow move the mean where the noise is safe, not where the
deterministic lap is fastest. The anchor adds ``coeff * KL(N(mu_ref, s) || N(mu, s))`` to the actor's loss,
on the states of each PPO minibatch (the states PPO visits, so the imitated behaviour is held where the
student goes): ``mu`` the actor's mean, ``mu_ref`` a frozen copy's, ``s`` the actor's current std. With
one std the divergence is ``|mu - mu_ref|^2 / (2 s^2)`` summed over the action's 4 dims: a regression on
the reference's means in units of the exploration noise (the same before and after a tanh, a bijection).
In the spirit of kickstarting (Schmitt et al. 2018) and DAPG's demonstration term (Rajeswaran et al. 2018).
"""

from __future__ import annotations

import copy

import torch
from tensordict import TensorDictBase
from torchrl.modules import ProbabilisticActor

from ..models.policy import mean_module

REFERENCE_LOC_KEY = "anchor_loc"  # the reference's means, written once per collected batch by ``mark``


class PolicyAnchor:
    """A frozen copy of an actor's mean; ``loss(actor, minibatch)`` is the weighted KL from it.

    In: the actor to copy (its weights now are the reference), ``coeff`` (the KL's weight, > 0) and
    optionally ``state`` (a reference kept in a checkpoint, ``state_dict()``'s output). ``loss`` takes the
    live actor and a minibatch holding the actor's observation keys and returns a scalar tensor that
    back-propagates into the live actor only; ``mark(batch)`` writes the reference's means into a batch
    once, so that the PPO epochs over its minibatches do not run the frozen copy again each time.
    """

    def __init__(self, actor: ProbabilisticActor, coeff: float, state: dict | None = None):
        if not coeff > 0:
            raise ValueError(f"a policy anchor needs a weight > 0, got {coeff}")
        self.coeff = float(coeff)
        self.reference = copy.deepcopy(mean_module(actor)).requires_grad_(False).eval()
        if state is not None:
            self.reference.load_state_dict(state)

    def state_dict(self) -> dict:
        return self.reference.state_dict()

    @torch.no_grad()
    def reference_loc(self, batch: TensorDictBase) -> torch.Tensor:
        return self.reference(batch.select(*self.reference.in_keys).clone())["loc"]

    def mark(self, batch: TensorDictBase) -> None:
        batch[REFERENCE_LOC_KEY] = self.reference_loc(batch)

    def loss(self, actor: ProbabilisticActor, batch: TensorDictBase) -> torch.Tensor:
        live = mean_module(actor)
        ref_loc = batch[REFERENCE_LOC_KEY] if REFERENCE_LOC_KEY in batch.keys() else self.reference_loc(batch)
        out = live(batch.select(*live.in_keys).clone())
        kl = ((out["loc"] - ref_loc) ** 2 / (2.0 * out["scale"].detach() ** 2)).sum(-1)
        return self.coeff * kl.mean()
