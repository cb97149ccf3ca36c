"""Imitation warm start for PPO: demonstrations from the baseline planner, regression of the actor on them.

The teacher is the framework's spline planner (``envs/baseline.py``) with its own speed limits, reading
the simulator's state; the student sees only its observations (state, and the transform chain's
features). The executed action carries Gaussian noise while the label stays the teacher's clean action
(DART, Laskey et al. 2017), and later rounds let the student fly while the teacher labels (DAgger), so
the data covers the states a slightly wrong student drifts into. The teacher follows its path from the
point nearest the drone (``tracking="path"``), so its label stays right when the student is off schedule.
"""

from __future__ import annotations

import copy
import multiprocessing as mp
import time
from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from ..envs.baseline import BaselinePolicy
from ..models.policy import mean_module
from ..workers import die_with_parent, kill_processes
from ..sim.rival import RivalParams
from .config import WarmStartParams

__all__ = ["collect_demonstrations", "dagger", "fit_actor", "load_demonstrations", "save_demonstrations", "TEACHER_KEY"]

TEACHER_KEY = "teacher_action"
_frames_done = None  # a worker's shared counter of the frames collected so far (set by _start_worker)


def _start_worker(counter) -> None:
    global _frames_done
    die_with_parent()
    _frames_done = counter


def _collect(make_env, params: WarmStartParams, keys: list, frames: int, seed: int, student=None,
             on_frames=None) -> TensorDict:
    """``frames`` observations labelled by the teacher; the teacher flies (``student=None``) or the student does
    (its deterministic action), with ``params.action_noise`` on the executed action either way.

    ``make_env()`` gives one env or a batch of N (``num_envs=N``): then N races fly at once, env ``i`` seeded
    ``seed + i``, one teacher per race, one student pass per step; a finished race is reset alone."""
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    torch.set_num_threads(1)
    env = make_env()
    batched = bool(env.batch_size)
    limits = RivalParams(max_speed=params.teacher_speed, max_accel=params.teacher_accel,
                         climb_fraction=params.teacher_climb_fraction)
    teachers = [BaselinePolicy(race, limits, tracking="path", launch=params.teacher_launch,
                               moving=params.teacher_moving) for race in env.base_env.races]
    rng = np.random.default_rng(seed)
    rows, count, reported = [], 0, time.monotonic()
    env.set_seed(seed)
    td = env.reset()
    for teacher in teachers:
        teacher.reset()
    try:
        while count < frames:
            label = np.stack([teacher() for teacher in teachers])
            obs = td.select(*keys).clone()
            if student is None:
                action = label
            else:  # on a shallow copy: the student's outputs stay out of the recorded row
                with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
                    action = student(obs.copy())["action"].numpy().reshape(label.shape)
            executed = np.clip(action + rng.normal(0.0, params.action_noise, label.shape), -1.0, 1.0).astype(np.float32)
            if not batched:
                obs, label, executed = obs.unsqueeze(0), label, executed[0]
            obs[TEACHER_KEY] = torch.as_tensor(label)
            rows.append(obs)
            count += obs.shape[0]
            if _frames_done is not None:  # in a pool's worker: the parent reports the sum
                with _frames_done.get_lock():
                    _frames_done.value += obs.shape[0]
            elif on_frames is not None and time.monotonic() > reported + 1.0:
                on_frames(count)
                reported = time.monotonic()
            td["action"] = torch.as_tensor(executed)
            td, td_next = env.step_and_maybe_reset(td)
            done = td["next", "done"].reshape(-1)
            td = td_next
            for i in torch.nonzero(done).flatten().tolist():
                teachers[i].reset()
    finally:
        env.close()
    return torch.cat(rows)[:frames]


def collect_demonstrations(make_env, params: WarmStartParams, keys: list, frames: int, seed: int, workers: int = 2,
                           student=None, on_frames=None) -> TensorDict:
    """``frames`` observations (the entries ``keys``, e.g. the actor's ``in_keys``) with the teacher's action
    under ``"teacher_action"``, flown by the teacher or by ``student``.

    ``make_env`` builds the training env (a picklable ``EnvFactory``, transforms included; one env or a
    batch, ``num_envs``); ``workers`` processes collect a share each (spawned: TorchRL forbids fork after
    import). On any exception, an interrupt or a dead worker included, the workers are killed before it
    propagates. ``on_frames(n)``, if given, is called about once a second with the frames collected so far.
    """
    workers = max(1, min(workers, frames))
    shares = [frames // workers + (i < frames % workers) for i in range(workers)]
    per_worker = getattr(make_env, "num_envs", None) or 1  # a batched env seeds its envs seed, seed + 1, ...
    seeds = [seed * 1000 + i * per_worker for i in range(workers)]
    if workers == 1:
        return _collect(make_env, params, keys, shares[0], seeds[0], student, on_frames)
    context = mp.get_context("spawn")
    counter = context.Value("q", 0)
    # a dead worker: BrokenProcessPool; die_with_parent runs before a worker waits for its task, so a worker
    # whose run was killed before the task reached it does not wait forever
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_start_worker, initargs=(counter,))
    try:
        futures = [pool.submit(_collect, make_env, params, keys, share, s, student) for share, s in zip(shares, seeds)]
        while True:
            finished, running = wait(futures, timeout=1.0, return_when=FIRST_EXCEPTION)
            failed = [f.exception() for f in finished if f.exception() is not None]
            if failed:
                raise failed[0]
            if not running:
                break
            if on_frames is not None:
                on_frames(counter.value)
        parts = [f.result() for f in futures]
    except BaseException:  # an interrupt, a dead worker: no worker is left running
        workers_left = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        kill_processes(workers_left)
        raise
    pool.shutdown()
    return torch.cat(parts)


def dagger(make_env, actor, params: WarmStartParams, distribution: str, seed: int, workers: int = 2,
           progress=None, done: list[dict] | None = None, data: TensorDict | None = None, on_round=None,
           on_frames=None) -> list[dict]:
    """DAgger (Ross et al. 2011): round 0 the teacher flies, later rounds the student flies; every round's
    frames are labelled by the teacher, aggregated, and the actor is refitted on all of them.

    Returns one summary per round: frames so far and the final fit loss. A warm start cut off after some
    rounds continues from them: ``done`` (their summaries) and ``data`` (their frames), with ``actor`` as
    fitted after the last of them; round ``r`` always collects from the seeds of round ``r``.
    ``on_round(rounds, data)`` is called after each round (to save them); ``progress(summary)`` too;
    ``on_frames(n)`` about once a second while a round collects (``n``: its frames so far, across the workers).
    """
    per_round = [params.frames // params.rounds + (r < params.frames % params.rounds) for r in range(params.rounds)]
    keys = list(actor.in_keys)
    rounds = list(done or [])
    for r in range(len(rounds), params.rounds):
        student = None if r == 0 else copy.deepcopy(actor).eval()
        new = collect_demonstrations(make_env, params, keys, per_round[r], seed * 100 + r, workers, student, on_frames)
        data = new if data is None else torch.cat([data, new])
        losses = fit_actor(actor, data, params, distribution)
        rounds.append({"round": r, "frames": int(data.shape[0]), "flown_by": "teacher" if r == 0 else "student",
                       "mse": losses[-1]})
        if on_round is not None:
            on_round(rounds, data)
        if progress is not None:
            progress(rounds[-1])
    return rounds


def fit_actor(actor, demos: TensorDict, params: WarmStartParams, distribution: str, progress=None) -> list[float]:
    """Regress the actor's mean on the teacher's actions (MSE in the distribution's own space: pre-tanh for
    TanhNormal, so saturated commands stay reachable); returns the loss of each epoch.

    Only the parameters that produce ``loc`` train (the std is the schedule's or its own parameter). Unless
    ``params.features``, the PointNet features are zeroed for the regression, the obstacle sectors not (see ``WarmStartParams``).
    """
    from ..models.config import FEATURES_KEY

    module = mean_module(actor)
    trainable = [p for n, p in module.named_parameters() if not n.endswith("log_std")]
    opt = torch.optim.Adam(trainable, lr=params.lr)
    if not params.features and FEATURES_KEY in demos.keys(True):
        demos = demos.clone()
        demos[FEATURES_KEY] = torch.zeros_like(demos[FEATURES_KEY])
    target = demos[TEACHER_KEY]
    if distribution == "tanh_normal":
        target = torch.atanh(target.clamp(-0.97, 0.97))
    n = demos.shape[0]
    losses = []
    module.train()
    for epoch in range(params.epochs):
        total, count = 0.0, 0
        for idx in torch.randperm(n).split(params.minibatch_size):
            loc = module(demos[idx].clone())["loc"]
            loss = torch.nn.functional.mse_loss(loc, target[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total, count = total + float(loss.detach()) * len(idx), count + len(idx)
        losses.append(total / max(count, 1))
        if progress is not None:
            progress(epoch, losses[-1])
    return losses


DEMOS_FORMAT = "uav-torchrl-warm-start-v1"


def save_demonstrations(path: Path, rounds: list[dict], data: TensorDict) -> Path:
    """The finished DAgger rounds and their frames, atomically (tensors and plain values only)."""
    import io

    from ..files.atomic import atomic_write_bytes

    buf = io.BytesIO()
    torch.save({"format": DEMOS_FORMAT, "rounds": rounds, "data": data.to_dict()}, buf)
    return atomic_write_bytes(path, buf.getvalue())


def load_demonstrations(path: Path) -> tuple[list[dict], TensorDict]:
    """``(rounds, data)`` as ``save_demonstrations`` wrote them; one-line errors for a foreign file."""
    from .checkpoint import safe_torch_load

    state = safe_torch_load(path, what="uav-torchrl warm-start file")
    if not isinstance(state, dict) or state.get("format") != DEMOS_FORMAT:
        raise ValueError(f"{str(path)!r} is not a uav-torchrl warm-start file (expected format {DEMOS_FORMAT!r})")
    data = TensorDict.from_dict(state["data"], batch_size=[len(state["data"][TEACHER_KEY])])
    return state["rounds"], data
