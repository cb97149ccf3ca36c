"""Parameters of PPO, the collectors and the training run (``conf/algo``, ``conf/collector``, ``train``)."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Optional

from ..envs.baseline import LAUNCHES, MOVING

COLLECTORS = ("sync", "multi_sync", "ray")
DEVICES = ("auto", "cpu", "cuda")


CRITIC_LOSSES = ("smooth_l1", "l2", "l1")


@dataclass
class WarmStartParams:
    """Imitation warm start: before PPO, fit the actor to a teacher (the baseline planner, faster) by
    regression on its actions, then train only the critic for ``critic_batches`` PPO batches.

    The teacher reads the simulator (privileged); the student only its observations. ``frames=0``: off.
    """

    frames: int = 0  # demonstration frames (0 = no warm start: PPO from scratch)
    teacher_speed: float = 15.0  # m/s: the planner's speed limit (the rival flies 10)
    teacher_accel: float = 10.0  # m/s^2 (the rival: 5)
    teacher_climb_fraction: float = 0.2  # its path's climb waypoint this far to the first gate (the rival's: 0.2)
    teacher_launch: str = "path"  # path | direct: from the start, fly at the first gate at the speed cap, then the path
    # timed | reactive: moving obstacles crossed where their schedule finds them away (the rival's planner), or
    # kept clear of by turning or slowing the command from where they are and go (sim/avoid.py)
    teacher_moving: str = "timed"
    action_noise: float = 0.05  # std of the noise on the EXECUTED action (labels stay clean): states off the line
    rounds: int = 3  # DAgger rounds: the teacher flies the first, the student the others (teacher labels)
    epochs: int = 30  # regression epochs over all the data after each round
    lr: float = 1e-3
    minibatch_size: int = 256
    critic_batches: int = 2  # PPO batches that train the critic only, so the advantages make sense first
    # false: the regression sees the PointNet features zeroed (the state and any obstacle sectors as they are),
    # so the features' weights stay at their zero init and PPO learns what they add; true: regress on them too
    # (30k frames of 256-d features overfit: the student then crashed in every evaluation)
    features: bool = False

    def __post_init__(self) -> None:
        if self.frames < 0 or self.epochs < 1 or self.minibatch_size < 1 or self.critic_batches < 0 or self.rounds < 1:
            raise ValueError(f"algo.warm_start needs frames >= 0, rounds, epochs, minibatch_size >= 1, critic_batches >= 0; "
                             f"got {self.frames}, {self.rounds}, {self.epochs}, {self.minibatch_size}, {self.critic_batches}")
        if self.teacher_moving not in MOVING:
            raise ValueError(f"algo.warm_start.teacher_moving must be one of {MOVING}, got {self.teacher_moving!r}")
        if self.teacher_launch not in LAUNCHES:
            raise ValueError(f"algo.warm_start.teacher_launch must be one of {LAUNCHES}, got {self.teacher_launch!r}")
        if not 0.0 < self.teacher_climb_fraction < 1.0:
            raise ValueError(f"algo.warm_start.teacher_climb_fraction must lie in (0, 1), got {self.teacher_climb_fraction}")
        if not (self.teacher_speed > 0 and self.teacher_accel > 0 and self.lr > 0 and self.action_noise >= 0):
            raise ValueError(f"algo.warm_start needs teacher_speed, teacher_accel, lr > 0 and action_noise >= 0; got "
                             f"{self.teacher_speed}, {self.teacher_accel}, {self.lr}, {self.action_noise}")


@dataclass
class PPOParams:
    """Clipped-surrogate PPO with GAE (``ClipPPOLoss`` + ``GAE``) and Adam."""

    lr: float = 3e-4
    clip_epsilon: float = 0.2
    epochs: int = 8  # passes over each batch
    minibatch_size: int = 1024
    gamma: float = 0.99
    lmbda: float = 0.95
    entropy_coeff: float = 0.0
    critic_coeff: float = 0.5
    max_grad_norm: float = 1.0
    normalize_advantage: bool = True
    anneal_lr: bool = False  # linearly to 0 over collector.total_frames
    critic_loss: str = "smooth_l1"  # smooth_l1 | l2 | l1 (ClipPPOLoss's loss_critic_type)
    # > 0: add this weight x KL(policy PPO started from || actor) to the actor's loss (algo/anchor.py), on
    # each minibatch's states; the reference is the imitated policy after a warm start, else the policy
    # at the first PPO batch (the resumed one), and checkpoints keep it
    anchor_coeff: float = 0.0
    warm_start: WarmStartParams = field(default_factory=WarmStartParams)

    def __post_init__(self) -> None:
        if not self.lr > 0:
            raise ValueError(f"algo.lr must be > 0, got {self.lr}")
        if not 0 < self.clip_epsilon < 1:
            raise ValueError(f"algo.clip_epsilon must be in (0, 1), got {self.clip_epsilon}")
        if not (0 < self.gamma <= 1 and 0 <= self.lmbda <= 1):
            raise ValueError(f"algo.gamma must be in (0, 1] and algo.lmbda in [0, 1], got {self.gamma}, {self.lmbda}")
        for name in ("epochs", "minibatch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"algo.{name} must be >= 1, got {getattr(self, name)}")
        if self.critic_loss not in CRITIC_LOSSES:
            raise ValueError(f"algo.critic_loss must be one of {CRITIC_LOSSES}, got {self.critic_loss!r}")
        for name in ("entropy_coeff", "critic_coeff", "max_grad_norm", "anchor_coeff"):
            if getattr(self, name) < 0:
                raise ValueError(f"algo.{name} must be >= 0, got {getattr(self, name)}")


@dataclass
class CollectorParams:
    """How frames are gathered: ``sync`` (one process), ``multi_sync`` (worker processes), ``ray``."""

    kind: str = "multi_sync"
    total_frames: int = 3_000_000
    frames_per_batch: int = 8192
    workers: int = 2  # processes for multi_sync / ray actors
    envs_per_worker: int = 1  # races per process, stepped as one batch in one PyBullet world (1: one env)
    ray_num_cpus: Optional[int] = None  # local Ray instance size; null = workers
    worker_timeout_s: float = 600.0  # no batch for this long, or a worker process died: the run stops, clearly
    reset_each_batch: bool = False  # reset (and reseed) the envs at every batch: with kind=sync a resumed
    # run then reproduces the batches of an uninterrupted one exactly; off by default because it cuts
    # every episode that is still running at a batch boundary

    def __post_init__(self) -> None:
        if self.kind not in COLLECTORS:
            raise ValueError(f"collector.kind must be one of {COLLECTORS}, got {self.kind!r}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name not in ("kind", "reset_each_batch") and value is not None and value < 1:
                raise ValueError(f"collector.{f.name} must be >= 1, got {value}")
        if self.frames_per_batch > self.total_frames:
            raise ValueError(
                f"collector.frames_per_batch ({self.frames_per_batch}) must be <= collector.total_frames ({self.total_frames})"
            )
        envs = self.envs_per_worker * (1 if self.kind == "sync" else self.workers)
        if self.frames_per_batch % envs:
            raise ValueError(
                f"collector.frames_per_batch ({self.frames_per_batch}) must be a multiple of the envs it collects from "
                f"({envs}: collector.workers x collector.envs_per_worker)"
            )

    @property
    def num_envs(self) -> int | None:
        """``num_envs`` of each worker's env (``make_torchrl_env``): None for one unbatched env."""
        return self.envs_per_worker if self.envs_per_worker > 1 else None


SELECT_RULES = ("best_eval", "final")  # what best.pt holds: the best periodic evaluation's weights, or the last ones


@dataclass
class RunParams:
    """Evaluation, checkpointing and plotting cadence of a training run, and its checkpoint rule."""

    eval_every_frames: int = 100_000
    eval_episodes: int = 10
    checkpoint_every_frames: int = 100_000
    plot_every_batches: int = 5
    select: str = "best_eval"  # best.pt: best_eval = the best periodic evaluation; final = the last weights
    record_every_episodes: int = 0  # > 0: every K-th training episode of each env to <run>/episodes/*.mcap
    eval_env: Any = None  # env.* overrides of the periodic evaluation, e.g. {spawn: start}; null = none
    # a curriculum in one run: [{from_frames: N, env: {...}, reward: {...}, ...}, ...], each entry's config
    # sections merged over the run's from that frame on (algo/stages.py); [] = one stage
    stages: list = field(default_factory=list)

    def __post_init__(self) -> None:
        for name in ("eval_every_frames", "eval_episodes", "checkpoint_every_frames", "plot_every_batches"):
            if getattr(self, name) < 1:
                raise ValueError(f"train.{name} must be >= 1, got {getattr(self, name)}")
        if self.record_every_episodes < 0:
            raise ValueError(f"train.record_every_episodes must be >= 0 (0 = off), got {self.record_every_episodes}")
        if self.select not in SELECT_RULES:
            raise ValueError(f"train.select must be one of {list(SELECT_RULES)}, got {self.select!r}")
