"""Faults on purpose: signals in the warm start and the PPO loop, a full disk, an unwritable folder, a
non-finite update, two runs on one folder, dead and hung workers. Each leaves what was written intact.

The kill -9 sweep over the training phases is ``python -m tests.fault_injection`` (docs/fault_injection.md).
"""

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from uav_torchrl.algo.checkpoint import load_checkpoint
from uav_torchrl.signals import Stop
from uav_torchrl.files.run_lock import RunFolderInUse, RunLock

from .fault_injection import group_alive, status
from .test_train import tiny, uav_train

DATA = Path(__file__).parent / "data"
WARM = ["algo.warm_start.frames=3000", "algo.warm_start.rounds=3", "algo.warm_start.epochs=2",
        "collector.envs_per_worker=4"]


def start_train(*overrides, cwd: Path, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "uav_torchrl.cli.train", *overrides], cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True, **kwargs)


def wait_for(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


@pytest.fixture(scope="module")
def finished_256(tmp_path_factory) -> Path:
    """A finished 256-frame run, trained once for the tests of the ``finished_run`` group."""
    run = tmp_path_factory.mktemp("finished") / "run"
    first = uav_train(*tiny(run, 256), cwd=run.parent)
    assert first.returncode == 0, first.stderr[-2000:]
    return run


def finished_run(tmp_path: Path, source: Path) -> tuple[Path, Path, bytes]:
    """A copy of the finished run ``source`` in ``tmp_path``: its folder, its ``last.pt`` and that file's bytes
    (to check it stays intact)."""
    run = tmp_path / "run"
    shutil.copytree(source, run, ignore=shutil.ignore_patterns("*.lock"))
    last = run / "checkpoints" / "last.pt"
    return run, last, last.read_bytes()


# SIGTERM goes through the same handler (test_a_signal_inside_a_held_block_... tries both): make test-all
@pytest.mark.parametrize("signum", [signal.SIGINT, pytest.param(signal.SIGTERM, marks=pytest.mark.slow)])
def test_a_signal_in_the_warm_start_exits_cleanly_and_resume_keeps_the_finished_rounds(tmp_path, signum):
    run = tmp_path / "run"
    # started with SIGINT ignored, as a background job of a non-interactive shell starts it: the run sets its own
    proc = start_train(*tiny(run, 512, *WARM), cwd=tmp_path,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    wait_for(lambda: (run / "checkpoints" / "last.pt").is_file(), 120, "the first warm-start round")
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-2000:]
    assert "during the warm start after 1 of 3 rounds" in err and "continues from round 1" in err
    assert status(run).get("phase") == "done"
    wait_for(lambda: not group_alive(proc.pid), 10, "the warm-start workers to exit")  # they die with the run
    state = load_checkpoint(run / "checkpoints" / "last.pt")
    assert state["extra"]["warm_start_rounds"] == 1 and state["frames"] == 0
    resumed = uav_train(*tiny(run, 512, *WARM), f"resume={run / 'checkpoints' / 'last.pt'}", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    rounds = json.loads((run / "warm_start.json").read_text())["rounds"]
    assert [r["frames"] for r in rounds] == [1000, 2000, 3000]  # round 0 kept, rounds 1 and 2 flown after
    assert json.loads((run / "summary.json").read_text())["frames"] == 512


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_a_held_block_is_raised_when_the_block_ends(signum):
    stop = Stop(urgent=True)
    try:
        finished = []
        with pytest.raises(KeyboardInterrupt):
            with stop.held():
                os.kill(os.getpid(), signum)
                time.sleep(0.05)  # the handler has run by now: the block goes on regardless
                finished.append("after the signal")
        assert finished == ["after the signal"] and stop.requested
        with stop.held():  # the deferred raise is spent: a quiet block ends quietly
            pass
    finally:
        stop.restore()


def test_sigterm_while_the_collector_starts_its_workers_stops_cleanly_and_does_not_hang(tmp_path):
    """Between the warm start and the first batch the collector spawns its workers (seconds): a signal there
    ends the run with one line, no worker left, and a process that exits (TorchRL's weight-sync scheme of a
    half-built collector used to block the interpreter's exit for ever)."""
    run = tmp_path / "run"
    overrides = [o.replace("collector=sync", "collector=multi_sync") for o in tiny(run, 100_000)]
    proc = start_train(*overrides, "collector.workers=2", cwd=tmp_path)
    wait_for(lambda: status(run).get("phase") == "start_collector", 120, "the collector's start")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-2000:]
    # one line of the run says it, with no traceback of its own (a worker cut off while it unpickles its
    # task may print its own error, and multiprocessing's resource tracker a warning on its semaphores)
    assert any(line.startswith("uav-train: interrupted (SIGTERM) while the collector started")
               for line in err.splitlines()) and "uav_torchrl" not in err.split("Traceback")[-1], err[-2000:]
    assert all("spawn_main" in tb or "resource_tracker" in tb for tb in err.split("Traceback")[1:]), err[-2000:]
    assert status(run)["phase"] == "done" and status(run)["interrupted"] is True
    wait_for(lambda: not group_alive(proc.pid), 10, "the workers to exit")


def test_sigint_in_the_ppo_loop_saves_last_and_leaves_no_worker(tmp_path):
    run = tmp_path / "run"
    overrides = [o.replace("collector=sync", "collector=multi_sync") for o in tiny(run, 100_000)]
    proc = start_train(*overrides, "collector.workers=2", cwd=tmp_path)
    wait_for(lambda: (run / "checkpoints" / "last.pt").is_file(), 120, "the first batch")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-2000:]
    assert json.loads((run / "summary.json").read_text())["interrupted"] is True
    assert load_checkpoint(run / "checkpoints" / "last.pt")["frames"] >= 256
    wait_for(lambda: not group_alive(proc.pid), 10, "the workers to exit")


@pytest.mark.xdist_group("finished_run")
def test_a_full_disk_fails_clearly_and_keeps_the_previous_checkpoint(tmp_path, finished_256):
    run, last, before = finished_run(tmp_path, finished_256)

    def small_files():  # a file-size limit below a checkpoint: its write fails with EFBIG, the process lives
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (len(before) // 2, len(before) // 2))

    proc = subprocess.run([sys.executable, "-m", "uav_torchrl.cli.train", *tiny(run, 768), f"resume={last}"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300, preexec_fn=small_files)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines()[-1].startswith("error: could not write the run's files:")
    assert "File too large" in proc.stderr and "Traceback" not in proc.stderr
    assert last.read_bytes() == before  # the checkpoint the failed write would have replaced
    assert not list((run / "checkpoints").glob(".*.tmp"))


def as_a_user_without_write_access() -> dict | None:
    """``subprocess`` arguments that run this Python as a user for whom a 0555 folder is read-only: the
    current user, or ``nobody`` when running as root (root writes anywhere); None if nobody cannot run it."""
    if os.geteuid() != 0:
        return {}
    drop = {"user": 65534, "group": 65534, "extra_groups": []}
    try:
        subprocess.run([sys.executable, "-c", "pass"], check=True, timeout=60, capture_output=True, **drop)
    except (OSError, subprocess.CalledProcessError):
        return None
    return drop


def test_an_unwritable_run_folder_is_refused_in_one_line(tmp_path):
    blocked = tmp_path / "a_file"
    blocked.write_text("a file where the run folder's parent should be")
    proc = uav_train(*tiny(blocked / "run", 256), cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines()[-1] == (
        f"error: run folder {blocked / 'run'} is not writable: Not a directory (choose another hydra.run.dir=)")

    drop = as_a_user_without_write_access()
    if drop is None:
        pytest.skip("running as root, and user nobody cannot run this Python: the read-only folder case is not tried")
    folder = tmp_path / "readonly"
    folder.mkdir()
    folder.chmod(0o555)
    tmp_path.chmod(0o755)
    env = {**os.environ, "MPLCONFIGDIR": "/tmp", "HOME": "/tmp"}
    proc = subprocess.run([sys.executable, "-m", "uav_torchrl.cli.train", *tiny(folder / "run", 256)], cwd="/",
                          capture_output=True, text=True, timeout=120, env=env, **drop)
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines()[-1] == (
        f"error: run folder {folder / 'run'} is not writable: Permission denied (choose another hydra.run.dir=)")
    assert not (folder / "run").exists()


@pytest.mark.xdist_group("finished_run")
def test_a_non_finite_update_stops_the_run_and_overwrites_no_checkpoint(tmp_path, finished_256):
    run, last, before = finished_run(tmp_path, finished_256)
    # Adam moves every weight by ~lr per step: at lr=1e30 the next forward overflows to inf, the loss to nan
    proc = uav_train(*tiny(run, 768), f"resume={last}", "algo.lr=1e30", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr[-2000:]
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith("error: non-finite loss (nan) in PPO batch 2") and "checkpoints written before are intact" in line
    assert last.read_bytes() == before


def test_two_runs_on_one_folder_are_refused_and_a_killed_runs_lock_does_not_block(tmp_path):
    a = RunLock(tmp_path / "run")
    with pytest.raises(RunFolderInUse, match=rf"in use by another run \(pid {os.getpid()}\)"):
        RunLock(tmp_path / "run")
    a.release()
    RunLock(tmp_path / "run").release()
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from uav_torchrl.files.run_lock import RunLock; "
                               f"lock = RunLock({str(tmp_path / 'other')!r}); print('locked', flush=True); time.sleep(60)"],
                              stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "locked"
    proc = uav_train(*tiny(tmp_path / "other", 256), cwd=tmp_path)  # the real command line, refused
    assert proc.returncode == 2 and f"in use by another run (pid {holder.pid})" in proc.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "other" / ".hydra").exists()  # refused before Hydra wrote anything there
    holder.kill()
    holder.wait()
    RunLock(tmp_path / "other").release()  # kill -9 freed it


@pytest.mark.parametrize("fault", ["dies", pytest.param("hangs", marks=pytest.mark.slow)])  # hangs: make test-all (~45 s)
def test_a_worker_that_dies_or_hangs_ends_the_run_with_a_clear_error(tmp_path, fault):
    run = tmp_path / "run"
    overrides = [o.replace("collector=sync", "collector=multi_sync") for o in tiny(run, 100_000)]
    proc = start_train(*overrides, "collector.workers=2", "collector.worker_timeout_s=8", cwd=tmp_path)
    wait_for(lambda: (run / "checkpoints" / "last.pt").is_file(), 120, "the first batch")
    workers = [pid for pid in group_alive(proc.pid) if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()]
    assert workers, "no worker processes found"  # (the group also holds multiprocessing's resource tracker)
    os.kill(workers[0], signal.SIGKILL if fault == "dies" else signal.SIGSTOP)
    started = time.monotonic()
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1, err[-2000:]
    line = err.strip().splitlines()[-1]
    assert line.startswith("error: ") and ("worker died" if fault == "dies" else "a worker hangs") in line, line
    assert time.monotonic() - started < 60
    load_checkpoint(run / "checkpoints" / "last.pt")
    wait_for(lambda: not group_alive(proc.pid), 15, "the workers to be gone")


@pytest.mark.xdist_group("finished_run")
def test_the_status_file_names_the_phase_and_ends_done(finished_256):
    run = finished_256
    status = json.loads((run / "status.json").read_text())
    assert status["phase"] == "done" and status["frames"] == 256 and status["interrupted"] is False

