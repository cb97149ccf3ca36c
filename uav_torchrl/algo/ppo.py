"""The PPO training loop, top to bottom: collect, advantage, minibatch epochs, log, evaluate, checkpoint.

``train(cfg, out_dir)`` runs one training job and returns its final summary. Everything it writes lives
in ``out_dir``: ``metrics.csv``, ``tensorboard/``, ``curves.png``, ``checkpoints/{last,best,final}.pt``
and ``checkpoints/step_<frames>.pt``. SIGINT or SIGTERM saves ``last.pt`` before the process exits, and
``resume=PATH`` continues from any checkpoint with its frame counter.
"""

from __future__ import annotations

import math
import sys
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import torch
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE
from tqdm import tqdm

from ..envs.torchrl_env import EnvFactory
from ..files.atomic import atomic_write_json
from .metrics import MetricsLogger, experiment_loggers, plot_curves
from ..models.encoder import policy_pipeline, trains_encoder, weights_read
from ..models.policy import gaussian_head, make_actor_critic
from ..params import to_dict
from .anchor import PolicyAnchor
from .checkpoint import load_checkpoint, save_checkpoint, shipped_weights_digests
from .collectors import make_collector
from ..workers import kill_processes
from ..signals import Stop
from .guard import RunStatus, TrainingDiverged, Watchdog, WorkerFailure, check_finite
from .imitation import dagger, load_demonstrations, save_demonstrations
from .rollout_stats import episode_stats, eval_score, evaluate_policy


DEMOS_FILE = "warm_start.pt"  # the finished warm-start rounds' frames, beside last.pt


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device=cuda but no CUDA device is available (use device=auto or cpu)")
    return torch.device(name)


def warm_start(make_env, actor, cfg, out_dir: Path, save_round, resumed: tuple | None = None) -> None:
    """Imitation warm start (``algo.warm_start``): DAgger rounds with the planner as the teacher.

    After each round ``save_round(rounds, data)`` keeps it (``checkpoints/warm_start.pt`` and ``last.pt``),
    so an interrupted warm start resumes from its last finished round; ``resumed``: ``(rounds, data)``.
    """
    warm = cfg.algo.warm_start
    start = time.perf_counter()
    done, data = resumed if resumed is not None else ([], None)
    bar = tqdm(total=warm.frames, initial=done[-1]["frames"] if done else 0, dynamic_ncols=True, unit="frame",
               desc=f"warm start ({warm.rounds} round{'s' * (warm.rounds > 1)}, teacher {warm.teacher_speed} m/s)")
    state = {"before": bar.n, "round": len(done)}  # the frames of the finished rounds, the round collecting

    def on_frames(n: int) -> None:
        bar.update(max(0, min(state["before"] + n, warm.frames) - bar.n))
        bar.set_postfix_str(f"round {state['round'] + 1}/{warm.rounds} collecting")

    def progress(summary: dict) -> None:  # after a round's fit
        state.update(before=summary["frames"], round=summary["round"] + 1)
        bar.update(summary["frames"] - bar.n)
        bar.set_postfix_str(f"round {summary['round'] + 1}/{warm.rounds} fitted, mse={summary['mse']:.4f}")

    try:
        rounds = dagger(make_env, actor, warm, cfg.model.distribution, seed=cfg.seed,
                        workers=max(1, cfg.collector.workers), progress=progress, done=done, data=data,
                        on_round=save_round, on_frames=on_frames)
    finally:
        bar.close()
    atomic_write_json(out_dir / "warm_start.json", {"rounds": rounds, "seconds": round(time.perf_counter() - start, 1),
                                                    "params": to_dict(warm)})


def train(cfg, out_dir: Path) -> dict:
    """Run PPO as configured by ``cfg`` (a ``TrainConfig``) and write the run's artefacts to ``out_dir``."""
    out_dir = Path(out_dir)
    status = RunStatus(out_dir)
    status.set("start")
    stop = Stop(urgent=True)  # the PPO loop relaxes it: SIGTERM then waits for the end of the batch
    try:
        return _train(cfg, out_dir, status, stop)
    finally:
        stop.restore()


def _train(cfg, out_dir: Path, status: RunStatus, stop: Stop) -> dict:
    ckpt_dir = out_dir / "checkpoints"
    torch.manual_seed(cfg.seed)
    device = resolve_device(cfg.device)
    config = to_dict(cfg)
    pipeline = policy_pipeline(config.get("transforms"), cfg.model)
    weights = shipped_weights_digests(weights_read(pipeline, cfg.model))  # read at the start; in every checkpoint
    make_env = EnvFactory(config, pipeline=pipeline, num_envs=cfg.collector.num_envs)  # each worker's env(s)
    if cfg.train.record_every_episodes:  # recording wraps one unbatched env (checked in TrainConfig)
        train_env = EnvFactory(config, pipeline=pipeline,
                               record=(str(out_dir / "episodes"), cfg.train.record_every_episodes))
    else:
        train_env = make_env

    # ---- models, loss, optimiser ----------------------------------------------------------------
    probe = EnvFactory(config, pipeline=pipeline)()
    state_dim = probe.observation_spec["state"].shape[-1]
    probe.close()
    actor, critic = make_actor_critic(state_dim, cfg.model)
    actor, critic = actor.to(device), critic.to(device)
    loss_module = ClipPPOLoss(
        actor_network=actor,
        critic_network=critic,
        clip_epsilon=cfg.algo.clip_epsilon,
        entropy_coeff=cfg.algo.entropy_coeff,
        critic_coeff=cfg.algo.critic_coeff,
        normalize_advantage=cfg.algo.normalize_advantage,
        loss_critic_type=cfg.algo.critic_loss,
    )
    advantage = GAE(gamma=cfg.algo.gamma, lmbda=cfg.algo.lmbda, value_network=critic, average_gae=False,
                    deactivate_vmap=trains_encoder(cfg.model))
    optimizer = torch.optim.Adam(loss_module.parameters(), lr=cfg.algo.lr)
    frames, batches, best, warm_rounds = 0, 0, -math.inf, None
    anchor: PolicyAnchor | None = None  # set after the warm start (algo.anchor_coeff > 0)
    anchor_state = None
    if cfg.resume:
        state = load_checkpoint(cfg.resume)
        actor.load_state_dict(state["actor"])
        critic.load_state_dict(state["critic"])
        optimizer.load_state_dict(state["optimizer"])
        for group in optimizer.param_groups:  # the run's config decides the rate, not the checkpoint
            group["lr"] = cfg.algo.lr
        frames, batches = state["frames"], state["batches"]
        best = state["extra"].get("best_eval", -math.inf)
        warm_rounds = state["extra"].get("warm_start_rounds")  # set while the warm start was unfinished
        anchor_state = state["extra"].get("anchor")
    std = cfg.model.std
    gaussian_head(actor).set_std(std.value(frames))

    def checkpoint(name: str, eval_summary: dict | None = None, **extra) -> Path:
        status.set("checkpoint", frames, batches, file=name)
        path = save_checkpoint(
            ckpt_dir / name, actor=actor, critic=critic, optimizer=optimizer, frames=frames, batches=batches,
            config=config, eval_summary=eval_summary, weights=weights,
            extra={"best_eval": best, **({"anchor": anchor.state_dict()} if anchor else {}), **extra},
        )
        status.set(phase, frames, batches)
        return path

    # ---- imitation warm start, kept round by round ----------------------------------------------
    warm = cfg.algo.warm_start
    phase = "warm_start"
    if warm.frames and (not cfg.resume or warm_rounds is not None):
        resumed = None
        if warm_rounds:  # the finished rounds of the interrupted warm start, beside its checkpoint
            rounds, data = load_demonstrations(Path(cfg.resume).parent / DEMOS_FILE)
            resumed = (rounds[:warm_rounds], data[:rounds[warm_rounds - 1]["frames"]])

        kept = {"rounds": warm_rounds or 0, "checkpoint": cfg.resume}  # the finished rounds, and where they are

        def save_round(rounds: list[dict], data) -> None:
            with stop.held():  # a signal here waits until the files and ``kept`` agree
                status.set("checkpoint", file=DEMOS_FILE)
                save_demonstrations(ckpt_dir / DEMOS_FILE, rounds, data)
                kept.update(rounds=len(rounds), checkpoint=checkpoint("last.pt", warm_start_rounds=len(rounds)))

        try:
            status.set(phase)  # inside: a signal right after the phase is written is the warm start's
            warm_start(make_env, actor, cfg, out_dir, save_round, resumed)
        except KeyboardInterrupt:
            done = kept["rounds"]
            how = (f"resume={kept['checkpoint']} continues from round {done}" if done else
                   "no round had finished: run the command again")
            print(f"uav-train: interrupted ({stop.signal_name or 'SIGINT'}) during the warm start after {done} of "
                  f"{warm.rounds} rounds; {how}", file=sys.stderr)
            status.set("done", 0, 0, interrupted=True)
            return {"frames": 0, "batches": 0, "interrupted": True, "warm_start_rounds": done}
        except BrokenProcessPool as exc:
            raise WorkerFailure(f"a warm-start worker died ({exc}); the finished rounds are kept in "
                                f"{ckpt_dir / 'last.pt'} (resume= continues from them)") from None

    if cfg.algo.anchor_coeff > 0:  # the reference: a resumed run's own, else the policy PPO starts from
        anchor = PolicyAnchor(actor, cfg.algo.anchor_coeff, state=anchor_state)
        if not cfg.resume and not cfg.algo.warm_start.frames:
            print(f"uav-train: warning: algo.anchor_coeff={cfg.algo.anchor_coeff} holds PPO near its untrained initial "
                  "policy (algo.warm_start.frames=0 and no resume=); set algo.anchor_coeff=0 to learn without it",
                  file=sys.stderr)
    total = cfg.collector.total_frames
    if frames >= total:
        raise ValueError(f"resume checkpoint is already at {frames} frames >= collector.total_frames={total}")
    collector = logger = None

    def seed_next_batch(first: bool = False) -> None:
        # batch k is collected (and trained on) from seeds derived from (seed, k), so a resumed run
        # continues the same random streams (exact with collector=sync reset_each_batch=true). Only the
        # sync collector is reseeded between batches: TorchRL's multi-process collectors reset every env
        # in set_seed, which would cut each episode at the batch boundary without a done flag
        torch.manual_seed(cfg.seed * 1_000_003 + batches)
        if first or cfg.collector.kind == "sync":
            collector.set_seed(cfg.seed * 1_000_003 + batches)

    try:  # a signal while the workers start (seconds): stop here, nothing is lost, no half-built collector is left
        status.set("start_collector", frames, batches)  # inside: a signal right after the phase is written is this phase's
        collector = make_collector(cfg.collector, train_env, actor, total_frames=total - frames, device=str(device))
        seed_next_batch(first=True)
        logger = MetricsLogger(out_dir, experiment_loggers(out_dir, cfg.logger, out_dir.name, config))
        eval_config = {**config, "env": to_dict(cfg.eval_env_params())}
        # the periodic evaluation flies its episodes as one batch when the training envs are batched
        eval_batch = min(cfg.train.eval_episodes, cfg.collector.envs_per_worker)
        eval_env = EnvFactory(eval_config, pipeline=pipeline, num_envs=eval_batch if eval_batch > 1 else None)()
    except BaseException:
        _close_run(*(f for f in (logger and logger.close, collector and collector.shutdown) if f))
        if not stop.requested:  # TorchRL may turn the signal's KeyboardInterrupt into another error on its way out
            raise
        last = ckpt_dir / "last.pt"
        how = f"resume={last} continues the run" if last.is_file() else "nothing was trained yet: run the command again"
        print(f"uav-train: interrupted ({stop.signal_name or 'SIGINT'}) while the collector started, at {frames} "
              f"frames; {how}", file=sys.stderr)
        status.set("done", frames, batches, interrupted=True)
        return {"frames": frames, "batches": batches, "interrupted": True}
    next_eval = (frames // cfg.train.eval_every_frames + 1) * cfg.train.eval_every_frames
    next_ckpt = (frames // cfg.train.checkpoint_every_frames + 1) * cfg.train.checkpoint_every_frames
    bar = tqdm(total=total, initial=frames, unit="frame", desc="train", dynamic_ncols=True)
    workers = lambda: list(getattr(collector, "procs", None) or [])  # noqa: E731  (multi_sync's processes)
    watchdog = Watchdog(cfg.collector.worker_timeout_s, workers)

    def evaluate_and_keep_best() -> dict:
        """The periodic deterministic evaluation; ``best.pt`` follows the best one (``eval_score``)."""
        nonlocal best, phase
        phase = "evaluate"
        status.set(phase, frames, batches)
        ev = evaluate_policy(eval_env, actor, cfg.train.eval_episodes, seed=cfg.seed + 10_000)
        score = eval_score(ev)
        if cfg.train.select == "best_eval" and score > best:
            best = score
            checkpoint("best.pt", ev)
        return {f"eval/{k}": v for k, v in ev.items()}

    if warm.frames and frames == 0:  # the warm-started policy is a candidate for best.pt like any other
        logger.log(0, evaluate_and_keep_best())

    stop.urgent = False
    start, frames_at_start = time.perf_counter(), frames
    summary: dict = {}
    failure: Exception | None = None
    diverged = False
    batch_iter = iter(collector)
    try:
        while True:
            phase = "collect"
            status.set(phase, frames, batches)
            watchdog.arm()
            try:
                batch = next(batch_iter)
            except StopIteration:
                break
            watchdog.rest()
            phase = "update"
            status.set(phase, frames, batches)
            batch = batch.to(device)
            frames += batch.numel()
            batches += 1

            # 1. advantages on [..., T] batches, before flattening (GAE runs along the last dim)
            with torch.no_grad():
                advantage(batch)
            flat = batch.reshape(-1)
            if anchor is not None:
                anchor.mark(flat)  # the frozen reference's means, once for all the epochs

            # 2. PPO epochs over shuffled minibatches
            losses = {"loss_objective": 0.0, "loss_critic": 0.0, "loss_entropy": 0.0, **({"loss_anchor": 0.0} if anchor else {})}
            updates = 0
            for _ in range(cfg.algo.epochs):
                for idx in torch.randperm(flat.numel(), device=device).split(cfg.algo.minibatch_size):
                    out = loss_module(flat[idx])
                    if warm.frames and batches <= warm.critic_batches:  # the warm-started actor waits for the critic
                        loss = out["loss_critic"]
                    else:
                        loss = out["loss_objective"] + out["loss_critic"] + out.get("loss_entropy", 0.0)
                        if anchor is not None:
                            out["loss_anchor"] = anchor.loss(actor, flat[idx])
                            loss = loss + out["loss_anchor"]
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    grad_norm = torch.nn.utils.clip_grad_norm_(loss_module.parameters(), cfg.algo.max_grad_norm)
                    check_finite(loss, grad_norm, batches, frames)  # before the step: the weights stay finite
                    optimizer.step()
                    for k in losses:
                        losses[k] += float(out.get(k, torch.zeros(())).detach())
                    updates += 1

            # 3. schedules, then ship the new weights (std buffer included) to the collector
            gaussian_head(actor).set_std(std.value(frames))
            if cfg.algo.anneal_lr:
                for group in optimizer.param_groups:
                    group["lr"] = cfg.algo.lr * max(0.0, 1.0 - frames / total)
            collector.update_policy_weights_()
            seed_next_batch()

            # 4. log
            row = {f"loss/{k[5:]}": v / max(updates, 1) for k, v in losses.items()}
            row.update(episode_stats(batch))
            row["std"] = float(gaussian_head(actor).log_std.detach().exp().mean())
            row["fps"] = (frames - frames_at_start) / (time.perf_counter() - start)
            if frames >= next_eval:
                row.update(evaluate_and_keep_best())
                next_eval += cfg.train.eval_every_frames
            logger.log(frames, row)
            bar.update(batch.numel())
            bar.set_postfix(fps=f"{row['fps']:.0f}", ret=f"{row.get('train/return', float('nan')):.1f}",
                            gates=f"{row.get('train/gates', float('nan')):.1f}")
            if batches % cfg.train.plot_every_batches == 0:
                plot_curves(logger.rows, out_dir / "curves.png", title=str(out_dir.name))
            if frames >= next_ckpt:
                checkpoint(f"step_{frames}.pt")
                next_ckpt += cfg.train.checkpoint_every_frames
            checkpoint("last.pt")
            if stop.requested:
                break
        summary = {"frames": frames, "batches": batches, "interrupted": stop.requested}
        if not stop.requested:
            checkpoint("final.pt")
            if cfg.train.select == "final":  # best.pt by the rule asked for: the last weights
                checkpoint("best.pt")
    except KeyboardInterrupt:
        if watchdog.failure:
            failure = WorkerFailure(f"{watchdog.failure}; the run stops, {ckpt_dir / 'last.pt'} holds its last batch")
        summary = {"frames": frames, "batches": batches, "interrupted": True}
    except TrainingDiverged:
        diverged = True
        raise
    except RuntimeError as exc:
        if "At least one process failed" not in str(exc):  # how TorchRL's collector reports a dead worker
            raise
        failure = WorkerFailure(f"a collector worker died ({str(exc).split(': ', 1)[-1].split('.')[0]}); "
                                f"the run stops, {ckpt_dir / 'last.pt'} holds its last batch")
    finally:
        watchdog.stop()
        try:
            _close_run(lambda: None if diverged else checkpoint("last.pt"), bar.close,
                       lambda: logger.rows and plot_curves(logger.rows, out_dir / "curves.png", title=str(out_dir.name)),
                       logger.close, lambda: failure is not None and kill_processes(workers()), collector.shutdown,
                       eval_env.close)
        except Exception as exc:  # noqa: BLE001
            if failure is None:
                raise
            # after a worker failure TorchRL's shutdown may find a process still running (a loaded machine
            # is slow to answer it): the failure is what the user must read, the leftovers are killed
            kill_processes(workers())
            print(f"warning: closing the collector after the worker failure: {exc}", file=sys.stderr)
    status.set("done", frames, batches, interrupted=bool(summary.get("interrupted")))
    if failure is not None:
        raise failure
    return summary


def _close_run(*steps) -> None:
    """Run every cleanup step even if one fails (a full disk must not leave worker processes behind); the
    first failure is raised after the others ran."""
    first = None
    for step in steps:
        try:
            step()
        except Exception as exc:  # noqa: BLE001
            first = first or exc
    if first is not None:
        raise first
