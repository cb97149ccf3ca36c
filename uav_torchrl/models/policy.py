"""Actor and critic for PPO: MLP heads over the flight state and (optionally) PointNet features.

In: ``"state"`` (..., S); with ``use_features``, ``("lidar", "features")`` (..., F); with ``sectors=K > 0``,
``("lidar", "sectors")`` (..., K), the nearest segmented obstacle per bearing sector (``transforms.ObstacleSectors``,
written in the env's chain; (..., K * T) with ``sector_frames=T``: the last T scans' sectors). The features are written in the env
by the frozen pretrained encoder (``model.encoder.freeze=true``: once per frame, not once per PPO epoch),
or by an encoder module inside the actor and critic that PPO trains end to end (``freeze=false``;
``models/encoder.py``). Out: the actor writes ``loc``, ``scale``, ``action`` (..., 4) and ``action_log_prob``;
the critic writes ``state_value`` (..., 1). The action std is state-independent: either the seed paper's
schedule (``StdSchedule``, set from the frame counter) or learned. The settings (``ModelParams``) are in
``models/config.py``.
"""

from __future__ import annotations

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.modules.distributions import IndependentNormal

from .config import ModelParams, StdSchedule
from .encoder import encoder_modules

def state_scale(state_dim: int) -> torch.Tensor:
    """Per-entry divisors that bring the SI state vector to order one (see ``envs/observation.py``)."""
    gates = (state_dim - 13) // 6
    head = [10.0] * 3 + [1.0] * 3 + [5.0] * 3 + [1.0] * 4  # velocity, gravity, rates, last action
    return torch.tensor(head + [10.0, 10.0, 10.0, 1.0, 1.0, 1.0] * gates)


def mlp(in_dim: int, hidden: list, out_dim: int) -> nn.Sequential:
    layers, d = [], in_dim
    for h in hidden:
        layers += [nn.Linear(d, int(h)), nn.LayerNorm(int(h)), nn.Tanh()]
        d = int(h)
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


class Head(nn.Module):
    """Scaled state (+ features, + sectors) -> MLP. ``forward(state, [features], [sectors])`` -> (..., out_dim).

    The first layer's weights on every input beyond the state start at zero: a fresh head is a function
    of the state alone, and the point cloud's influence grows only where the gradient asks for it (after
    an imitation warm start on the state, PPO learns what the point cloud adds, e.g. the rival).
    ``feature_scale`` multiplies the PointNet features only (the first ``feature_dim`` extra inputs).
    """

    feature_scale = 1.0  # the class default also serves heads pickled before the setting existed

    def __init__(self, state_dim: int, feature_dim: int, hidden: list, out_dim: int, feature_scale: float = 1.0,
                 sector_dim: int = 0):
        super().__init__()
        self.register_buffer("scale", state_scale(state_dim))
        self.feature_scale = float(feature_scale)  # a setting of the config, not a weight (not in the state dict)
        self.scales_first = bool(feature_dim)
        self.net = mlp(state_dim + feature_dim + sector_dim, hidden, out_dim)
        if feature_dim or sector_dim:
            with torch.no_grad():
                self.net[0].weight[:, state_dim:].zero_()

    def forward(self, state: torch.Tensor, *extra: torch.Tensor) -> torch.Tensor:
        if self.feature_scale != 1.0 and extra and self.scales_first:
            extra = (extra[0] * self.feature_scale, *extra[1:])
        return self.net(torch.cat([state / self.scale, *extra], dim=-1))


class GaussianHead(nn.Module):
    """``Head`` for the mean and a state-independent std (a buffer set by the schedule, or learned)."""

    def __init__(self, head: Head, act_dim: int, std: StdSchedule):
        super().__init__()
        self.head = head
        # start from a near-zero mean (hover): a random initial mean commands several m/s in a random
        # direction and the first episodes all crash (CleanRL scales this layer the same way)
        last = head.net[-1]
        with torch.no_grad():
            last.weight.mul_(0.01)
            last.bias.zero_()
        log_std = torch.full((act_dim,), float(torch.tensor(std.init).log()))
        if std.learned:
            self.log_std = nn.Parameter(log_std)
        else:
            self.register_buffer("log_std", log_std)

    def set_std(self, std: float) -> None:
        if not isinstance(self.log_std, nn.Parameter):
            self.log_std.fill_(float(torch.tensor(std).log()))

    def forward(self, state: torch.Tensor, *features: torch.Tensor):
        loc = self.head(state, *features)
        return loc, self.log_std.exp().expand_as(loc)


def make_actor_critic(state_dim: int, params: ModelParams) -> tuple[ProbabilisticActor, ValueOperator]:
    """The PPO actor (``ProbabilisticActor``) and critic (``ValueOperator``)."""
    in_keys = params.input_keys
    feat = params.feature_dim if params.use_features else 0
    head = lambda out: Head(state_dim, feat, params.hidden, out, params.feature_scale, params.sector_inputs)  # noqa: E731
    gaussian = GaussianHead(head(4), 4, params.std)
    module = TensorDictModule(gaussian, in_keys=in_keys, out_keys=["loc", "scale"])
    critic = ValueOperator(head(1), in_keys=in_keys)
    if params.use_features and not params.encoder.freeze:
        actor_enc, critic_enc = encoder_modules(params.encoder)
        if actor_enc.module.encoder.out_dim != feat:
            raise ValueError(f"model.feature_dim={feat} but the encoder gives {actor_enc.module.encoder.out_dim} features")
        module = TensorDictSequential(actor_enc, module)
        critic = TensorDictSequential(critic_enc, critic)
    spec = Bounded(-1.0, 1.0, (4,), dtype=torch.float32)
    if params.distribution == "tanh_normal":
        dist, kwargs = TanhNormal, {"low": -1.0, "high": 1.0}
    else:
        dist, kwargs = IndependentNormal, {}
    actor = ProbabilisticActor(
        module, in_keys=["loc", "scale"], spec=spec, distribution_class=dist, distribution_kwargs=kwargs,
        return_log_prob=True,
    )
    return actor, critic


def mean_module(actor: ProbabilisticActor):
    """The actor's deterministic part (a TensorDictModule, or a Sequential with an encoder): observations in,
    ``loc`` and ``scale`` out."""
    return actor.module[0]


def gaussian_head(actor: ProbabilisticActor) -> GaussianHead:
    for m in actor.modules():
        if isinstance(m, GaussianHead):
            return m
    raise ValueError("the actor holds no GaussianHead")
