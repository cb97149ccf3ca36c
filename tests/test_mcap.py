"""MCAP episode logging: round trip of every topic, Foxglove schemas, signals, truncation, the CLIs."""

import json
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from uav_torchrl.envs.config import CONF_DIR
from uav_torchrl.recording import EpisodeRecorder, TruncatedEpisodeError, read_episode
from uav_torchrl.sim.track import load_track

from .cli_in_process import eval_in_process, run_main

TRACK = load_track(CONF_DIR / "track" / "soccer_easy.yaml")
STEPS = 60


def fake_episode(rng: np.random.Generator, steps: int = STEPS) -> list[dict]:
    out = []
    for i in range(steps):
        n = int(rng.integers(0, 50))
        pts = rng.normal(size=(n, 3)).astype(np.float32)
        q = rng.normal(size=4)
        out.append({
            "t_s": 0.05 * (i + 1), "position": rng.normal(size=3), "orientation": q / np.linalg.norm(q),
            "action": rng.uniform(-1, 1, 4).astype(np.float32), "reward_terms": {"progress": float(rng.normal()), "crash": 0.0},
            "next_gate": i // 10, "gates_passed": i // 10, "rival_position": rng.normal(size=3), "value": float(rng.normal()),
            "clouds": {"raw": pts, "downsampled": pts[: n // 2], "denoised": pts[: n // 2] + 1,
                       "segmented": (pts[: n // 2], rng.integers(0, 3, n // 2))},
        })
    return out


def write(path: Path, steps: list[dict], **kw) -> Path:
    with EpisodeRecorder(path, {"seed": 3, "config": {"a": [1, 2]}, "git_commit": "abc"}, track=TRACK, **kw) as rec:
        for s in steps:
            rec.log_step(s["t_s"], s["position"], s["orientation"], s["action"], s["reward_terms"], s["next_gate"],
                         s["gates_passed"], rival_position=s["rival_position"], rival_orientation=(0, 0, 0, 1),
                         clouds=s["clouds"], value=s["value"])
        rec.summary = {"return": 1.5, "gates_passed": 5, "lap_time_s": float("nan"), "crash_cause": "gate"}
    return path


def test_round_trip_every_topic(tmp_path):
    steps = fake_episode(np.random.default_rng(0))
    path = write(tmp_path / "episodes" / "ep_0.mcap", steps)
    assert not (tmp_path / "episodes" / "ep_0.mcap.part").exists()
    ep = read_episode(path)
    assert ep["complete"] and ep["error"] == ""
    n = len(steps)
    for topic in ("/drone/pose", "/rival/pose", "/lidar/raw", "/lidar/downsampled", "/lidar/denoised", "/lidar/segmented", "/rl/step"):
        assert ep["topics"][topic] == n, topic
    assert ep["topics"]["/tf"] == 2 * n and ep["topics"]["/rl/episode"] == 1
    pos = np.array([s["position"] for s in steps])
    np.testing.assert_allclose(ep["/drone/pose"]["position"], pos)
    np.testing.assert_allclose(ep["/tf"]["drone"]["translation"], pos)
    np.testing.assert_allclose(ep["/tf"]["drone"]["rotation"], [s["orientation"] for s in steps])
    np.testing.assert_allclose(ep["/rival/pose"]["position"], [s["rival_position"] for s in steps])
    assert ep["/tf"]["rival"]["parent"] == "world"
    np.testing.assert_allclose(ep["/drone/pose"]["t"], [s["t_s"] for s in steps], atol=1e-9)
    for i, s in enumerate(steps):
        for name in ("raw", "downsampled", "denoised"):
            np.testing.assert_array_equal(ep[f"/lidar/{name}"]["points"][i], s["clouds"][name])
        pts, labels = s["clouds"]["segmented"]
        np.testing.assert_array_equal(ep["/lidar/segmented"]["points"][i], pts)
        np.testing.assert_array_equal(ep["/lidar/segmented"]["labels"][i], labels)
    rl = ep["/rl/step"]
    np.testing.assert_array_equal(rl["step"], np.arange(n))
    np.testing.assert_array_equal(rl["action"], np.array([s["action"] for s in steps]))
    np.testing.assert_allclose(rl["reward_terms"]["progress"], [s["reward_terms"]["progress"] for s in steps])
    np.testing.assert_allclose(rl["value"], [s["value"] for s in steps])
    np.testing.assert_array_equal(rl["next_gate"], [s["next_gate"] for s in steps])
    summary = ep["/rl/episode"]
    assert summary["return"] == 1.5 and summary["crash_cause"] == "gate" and summary["lap_time_s"] is None
    assert summary["steps"] == n
    gates = ep["/gates"]
    assert [tuple(g.values()) for g in gates["gates"]] == [(g.x, g.y, g.z, g.yaw_deg, g.size) for g in TRACK.gates]
    np.testing.assert_array_equal(gates["next"], np.arange(6))  # the highlighted gate as it changes
    assert ep["track"]["gates"][3]["x"] == TRACK.gates[3].x
    meta = ep["metadata"]["episode"]
    assert meta["seed"] == "3" and meta["git_commit"] == "abc" and ep["config"] == {"a": [1, 2]}


def test_foxglove_schemas_and_no_overwrite(tmp_path):
    path = write(tmp_path / "ep_0.mcap", fake_episode(np.random.default_rng(1), 5))
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    by_topic = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    assert by_topic["/tf"].name == "foxglove.FrameTransform"
    assert by_topic["/drone/pose"].name == by_topic["/rival/pose"].name == "foxglove.PoseInFrame"
    assert all(by_topic[f"/lidar/{n}"].name == "foxglove.PointCloud" for n in ("raw", "downsampled", "denoised", "segmented"))
    assert by_topic["/gates"].name == "foxglove.SceneUpdate"
    assert by_topic["/rl/step"].encoding == "jsonschema" and json.loads(by_topic["/rl/step"].data)["title"]
    before = path.read_bytes()
    with pytest.raises(FileExistsError):
        EpisodeRecorder(path, {})
    assert path.read_bytes() == before


def test_truncated_file_clear_error_and_partial_recovery(tmp_path):
    path = write(tmp_path / "ep_0.mcap", fake_episode(np.random.default_rng(2), 200), flush_every_s=1.0)
    data = path.read_bytes()
    cut = tmp_path / "ep_1.mcap.part"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(TruncatedEpisodeError, match=r"cut short .* messages before the break are intact") as info:
        read_episode(cut)
    assert "recover=True" in str(info.value)
    ep = read_episode(cut, recover=True)
    assert not ep["complete"] and ep["messages"] > 0
    got = ep["topics"]["/rl/step"]
    assert 40 <= got < 200  # whole chunks before the break (one per simulated second here)
    full = read_episode(path)
    np.testing.assert_array_equal(ep["/rl/step"]["action"], full["/rl/step"]["action"][:got])
    assert ep["track"] is not None  # the metadata written at the start survives
    garbage = tmp_path / "ep_2.mcap"
    garbage.write_bytes(b"not an mcap file at all")
    with pytest.raises(TruncatedEpisodeError):
        read_episode(garbage)


RECORDING_SCRIPT = """
import signal, sys, time
import numpy as np
from uav_torchrl.recording.mcap_writer import EpisodeRecorder
# a test run started in the background (`make test &` from a script) hands its children SIGINT ignored:
# give this process Python's own handlers, as a terminal would
signal.signal(signal.SIGINT, signal.default_int_handler)
signal.signal(signal.SIGTERM, signal.SIG_DFL)
with EpisodeRecorder(sys.argv[1], {"seed": 0}) as rec:
    for i in range(100000):
        rec.log_step(0.05 * (i + 1), [i, 0, 2], [0, 0, 0, 1], [0, 0, 0, 0], {"progress": 1.0}, 0,
                     clouds={"raw": np.ones((10, 3), np.float32)})
        if i == 20:
            print("recording", flush=True)
        time.sleep(0.002)
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_mid_episode_leaves_a_valid_file(tmp_path, sig):
    path = tmp_path / "episodes" / "ep_0.mcap"
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(RECORDING_SCRIPT), str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "recording"
    time.sleep(0.1)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    if sig == signal.SIGINT:
        assert "KeyboardInterrupt" in err  # the signal went on to Python's own handler
    else:
        assert proc.returncode == -signal.SIGTERM
    ep = read_episode(path)
    assert ep["complete"] and ep["topics"]["/rl/step"] > 20
    assert ep["/rl/episode"]["interrupted"] == sig.name
    assert not path.with_name("ep_0.mcap.part").exists()


def run_cli(module: str, *overrides: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, *overrides], cwd=cwd, capture_output=True, text=True, timeout=300)


def test_eval_record_then_replay(tmp_path):
    out = tmp_path / "run"
    steps = eval_in_process("checkpoint=baseline", "episodes=1", "record=true", "plot=false",
                            f"hydra.run.dir={out}")["per_episode"][0]["steps"]
    ep = read_episode(out / "episodes" / "ep_0.mcap")
    assert ep["topics"]["/rl/step"] == ep["topics"]["/lidar/raw"] == steps
    assert ep["/rl/episode"]["gates_passed"] == 12 and ep["metadata"]["episode"]["checkpoint"] == "baseline"
    assert ep["config"]["episodes"] == 1 and len(ep["/gates"]["gates"]) == 12
    replay = tmp_path / "replay"
    proc = run_cli("uav_torchrl.cli.replay", f"path={out / 'episodes' / 'ep_0.mcap'}", f"hydra.run.dir={replay}", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (replay / "replay_topdown.png").stat().st_size > 10_000
    assert "/rl/step" in proc.stdout and "gates_passed: 12" in proc.stdout
    cut = tmp_path / "cut.mcap"
    data = (out / "episodes" / "ep_0.mcap").read_bytes()
    cut.write_bytes(data[: len(data) - 100])
    from uav_torchrl.cli.replay import main as replay_main

    code, err = run_main(replay_main, f"path={cut}", f"hydra.run.dir={tmp_path / 'r2'}")
    assert code == 2 and "cut short" in err
    shutil.rmtree(out / "episodes")


def test_torchrl_rollout_records_the_transform_clouds(tmp_path):
    from hydra import compose, initialize_config_dir

    from uav_torchrl.cli import app  # noqa: F401  (registers the schemas)
    from uav_torchrl.cli.schema import EvalConfig, validate
    from uav_torchrl.envs.torchrl_env import EnvFactory
    from uav_torchrl.recording.episode_record import record_rollout
    from uav_torchrl.params import to_dict

    with initialize_config_dir(str(CONF_DIR), version_base=None):
        cfg = validate(compose("eval"), EvalConfig)
    env = EnvFactory(to_dict(cfg), pipeline=[{"name": "VoxelDownsample", "voxel_size": 0.15, "max_points": 512}])()
    td = env.rollout(5)
    env.close()
    with EpisodeRecorder(tmp_path / "ep_0.mcap", {}) as rec:
        record_rollout(rec, td, [(0, 0, 0, 1)] * 5)
    ep = read_episode(tmp_path / "ep_0.mcap")
    assert ep["topics"]["/lidar/downsampled"] == ep["topics"]["/rl/step"] == 5
    keep = td["next", "lidar", "mask_ds"][2].bool()
    np.testing.assert_array_equal(ep["/lidar/downsampled"]["points"][2], td["next", "lidar", "points_ds"][2][keep].numpy())
    np.testing.assert_array_equal(ep["/rl/step"]["action"], td["action"].numpy())


def test_kill_9_mid_episode_leaves_a_part_file_whose_whole_chunks_the_mcap_reader_recovers(tmp_path):
    """What a hard kill leaves, read with the mcap library's own stream reader: every chunk the recorder
    ended before the kill (one at least every ``flush_every_s`` = 5 s of sim time, 100 steps here), in
    order and intact, plus the metadata written at the start; the steps after the last chunk are lost."""
    path = tmp_path / "episodes" / "ep_0.mcap"
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(RECORDING_SCRIPT), str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "recording"
    time.sleep(1.5)  # a few hundred steps: several whole chunks, then an open one
    proc.kill()
    proc.wait(timeout=30)
    part = path.with_name("ep_0.mcap.part")
    assert part.is_file() and not path.exists()
    with pytest.raises(TruncatedEpisodeError, match="recover=True"):
        read_episode(part)
    ep = read_episode(part, recover=True)
    steps = ep["topics"]["/rl/step"]
    assert not ep["complete"] and steps >= 100
    np.testing.assert_array_equal(ep["/drone/pose"]["position"][:, 0], np.arange(steps))  # a prefix, in order
    assert ep["metadata"]["episode"]["seed"] == "0"  # the metadata record written at the start
    with pytest.raises(FileExistsError, match="cut short by a hard kill"):
        EpisodeRecorder(path, {})  # the next recording refuses to overwrite the evidence


@pytest.mark.parametrize("name", ["ppo_pointnet_soccer_easy_lap.mcap", "ppo_mlp_scratch_lap.mcap"])
def test_the_shipped_recorded_laps_read_back_as_complete_laps(name):
    episode = read_episode(Path(__file__).resolve().parents[1] / "checkpoints" / name)
    assert episode["complete"] and episode["/rl/episode"]["completed"] and not episode["/rl/episode"]["crashed"]
    assert episode["/rl/episode"]["gates_passed"] == 12
    assert episode["/rl/episode"]["lap_time_s"] < episode["/rl/episode"]["rival_lap_time_s"]
