"""Tracks: the shipped layouts, the random generator, and clear errors for invalid track files."""

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from uav_torchrl.envs.baseline import BaselinePolicy
from uav_torchrl.envs.config import TrackSource
from uav_torchrl.sim.track import TrackError, load_track, random_track

from .conftest import make_env


def signed_area(track) -> float:
    c = track.centres
    x, y = c[:, 0], c[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def next_gate_bearings_deg(track):
    """Angle between each gate's flight direction and the direction to the next gate."""
    out = []
    for i, g in enumerate(track.gates):
        nxt = track.gates[(i + 1) % len(track.gates)]
        d = nxt.centre - g.centre
        cross = g.normal[0] * d[1] - g.normal[1] * d[0]
        out.append(abs(math.degrees(math.atan2(cross, g.normal[:2] @ d[:2]))))
    return np.array(out)


def test_soccer_easy_layout():
    track = TrackSource("soccer_easy").fixed
    assert len(track.gates) == 12
    assert 110 <= track.lap_length() <= 150
    assert signed_area(track) > 0  # counter-clockwise
    assert len({g.z for g in track.gates}) == 1 and all(g.size == 1.6 for g in track.gates)
    assert next_gate_bearings_deg(track).max() < 45  # the next gate is inside the 90 deg LiDAR view


def test_soccer_medium_varies_height_and_turns_tighter():
    easy, medium = TrackSource("soccer_easy").fixed, TrackSource("soccer_medium").fixed
    heights = [g.z for g in medium.gates]
    assert len(medium.gates) == 12 and max(heights) - min(heights) > 1.5
    assert signed_area(medium) > 0
    assert next_gate_bearings_deg(medium).max() > next_gate_bearings_deg(easy).max()


def test_random_tracks_are_seeded_valid_loops():
    a, b = random_track(np.random.default_rng(5)), random_track(np.random.default_rng(5))
    assert a == b
    for seed in range(10):
        t = random_track(np.random.default_rng(seed))
        assert len(t.gates) == 12 and signed_area(t) > 0
        assert np.all(np.abs(t.centres[:, 0]) < 52.5) and np.all(np.abs(t.centres[:, 1]) < 34)
        assert next_gate_bearings_deg(t).max() < 60
    assert random_track(np.random.default_rng(1)) != random_track(np.random.default_rng(2))


def write(tmp_path, data) -> str:
    path = tmp_path / "track.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


GOOD = {
    "name": "t",
    "start": {"x": 0, "y": 0, "z": 0.1, "yaw_deg": 0},
    "gates": [{"x": 10, "y": 0, "z": 2, "yaw_deg": 0, "size": 1.6}, {"x": 20, "y": 5, "z": 2, "yaw_deg": 30, "size": 1.6}],
}


def test_the_wide_generator_draws_smaller_rounder_higher_loops_of_10_to_12_gates():
    """conf/track/random_wide.yaml: seeded, valid, counter-clockwise, within its ranges; the defaults draw as before."""
    source = TrackSource("random_wide")
    rng = np.random.default_rng(3)
    tracks = [source.track(rng) for _ in range(40)]
    assert {len(t.gates) for t in tracks} == {10, 11, 12}
    for t in tracks:
        assert signed_area(t) > 0
        assert 1.2 <= t.centres[:, 2].min() and t.centres[:, 2].max() <= 5.0
    assert max(t.centres[:, 2].max() for t in tracks) > 4.5  # higher than the default generator's 4 m
    spans = [np.ptp(t.centres[:, 0]) for t in tracks]
    assert min(spans) < 35  # smaller loops: the default generator's span >= 48 m along the pitch (300 draws)
    again = TrackSource("random_wide")
    assert [g.centre.tolist() for g in again.track(np.random.default_rng(3)).gates] == [g.centre.tolist() for g in tracks[0].gates]
    with pytest.raises(TrackError, match="n_gates"):
        random_track(np.random.default_rng(0), n_gates=(12, 10))
    with pytest.raises(TrackError, match="harmonics"):
        random_track(np.random.default_rng(0), harmonics=0)
    with pytest.raises(TrackError, match="aspect_range"):
        random_track(np.random.default_rng(0), aspect_range=(1.5, 1.0))


def test_valid_track_file_loads(tmp_path):
    track = load_track(write(tmp_path, GOOD))
    assert track.name == "t" and len(track.gates) == 2


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(gates=d["gates"][:1]), "at least 2 gates"),
        (lambda d: d["gates"][1].update(x=10.5, y=0.0), "overlap"),
        (lambda d: d["gates"][0].update(size=0.0), "size must be > 0"),
        (lambda d: d["gates"][0].pop("yaw_deg"), "missing required key"),
        (lambda d: d.pop("start"), "missing required key"),
        (lambda d: d["gates"][0].update(z="high"), "finite number"),
    ],
)
def test_invalid_track_files_name_the_problem(tmp_path, mutate, message):
    import copy

    data = copy.deepcopy(GOOD)
    mutate(data)
    with pytest.raises(TrackError, match=message):
        load_track(write(tmp_path, data))


def test_missing_track_file_and_unknown_track_name():
    with pytest.raises(TrackError, match="does not exist"):
        TrackSource(None, track_file="/no/such/track.yaml")
    with pytest.raises(TrackError, match="unknown track 'nope'"):
        TrackSource("nope")


HELD_OUT = sorted((Path(__file__).resolve().parents[1] / "conf" / "track" / "held_out").glob("*.yaml"))


def test_held_out_tracks_are_valid_and_no_training_config_names_them():
    assert len(HELD_OUT) >= 5
    for path in HELD_OUT:
        track = load_track(path)
        assert len(track.gates) >= 10 and signed_area(track) > 0  # counter-clockwise, as the race is flown
    conf = Path(__file__).resolve().parents[1] / "conf"
    for cfg in [conf / "train.yaml", *(conf / "recipe").glob("*.yaml"), *(conf / "experiment").glob("*.yaml")]:
        assert "held_out/" not in cfg.read_text(), f"{cfg} trains on a held-out track"  # track: held_out/<name>, or its path


@pytest.mark.parametrize("path", HELD_OUT, ids=[p.stem for p in HELD_OUT])
def test_the_baseline_planner_laps_each_held_out_track(path):
    """What the rival can fly: the planner at its 10 m/s laps every held-out track without a collision."""
    env = make_env(noise=False, track_file=str(path))
    env.reset(seed=0)
    planner = BaselinePolicy(env)
    planner.reset()
    for _ in range(int(60 * 20)):
        *_, terminated, truncated, info = env.step(planner())
        if terminated or truncated:
            break
    assert info["completed"] and not info["crashed"], (path.stem, info["gates_passed"], info["crash_cause"])
    env.close()
