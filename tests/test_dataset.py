"""uav-dataset and the scan dataset format: keys/shapes/dtypes, determinism, held-out tracks, clean failures."""

import json
import sys

import numpy as np
import pytest
import torch

from uav_torchrl.data import KEYS, ScanWriter, load_scans, read_meta

SMALL = ["train_scans=24", "val_scans=10", "every=2", "max_episode_steps=30", "seed=3"]


@pytest.fixture(scope="module")
def cli_dataset(tmp_path_factory):
    """``uav-dataset`` run through its entry point in-process (a subprocess would spend seconds importing)."""
    from uav_torchrl.cli.dataset import main

    tmp = tmp_path_factory.mktemp("dataset")
    out = tmp / "scans"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", ["uav-dataset", *SMALL, f"out={out}", f"hydra.run.dir={tmp / 'run'}"])
        main()
    assert (out / "meta.json").is_file()
    return out


def test_cli_writes_the_format(cli_dataset):
    meta = read_meta(cli_dataset)
    rays = meta["rays"]
    assert meta["counts"] == {"train": 24, "val": 10} and meta["seed"] == 3
    assert set(meta["label_histogram"]["train"]) == {"no_hit", "background", "gate", "drone", "obstacle"}
    assert sum(meta["label_histogram"]["train"].values()) == 24 * rays
    expected = {
        "points": ((rays, 3), torch.float32), "mask": ((rays,), torch.bool),
        "truth_points": ((rays, 3), torch.float32), "truth_labels": ((rays,), torch.int64),
        "pose": ((7,), torch.float32), "episode": ((), torch.int64),
    }
    assert set(expected) == set(KEYS)
    for split, n in (("train", 24), ("val", 10)):
        td = load_scans(cli_dataset, split)
        assert td.batch_size == (n,)
        for key, (shape, dtype) in expected.items():
            assert td[key].shape == (n, *shape) and td[key].dtype == dtype, key
        mask, labels = td["mask"], td["truth_labels"]
        assert torch.all(td["points"][~mask] == 0)
        assert set(labels.unique().tolist()) <= {-1, 0, 1, 2}
        assert torch.all(td["truth_points"][labels < 0] == 0)
        assert torch.allclose(td["pose"][:, 3:].norm(dim=1), torch.ones(n), atol=1e-4)  # unit quaternions
    assert not list(cli_dataset.parent.glob(".scans.*"))  # the temporary folder is gone


def test_same_seed_same_data_in_process(cli_dataset, tmp_path):
    """The CLI's dataset equals one recorded in this process from the same composed config."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from uav_torchrl.cli.app import CONFIG_PATH
    from uav_torchrl.cli.dataset import make_dataset
    from uav_torchrl.cli.schema import DatasetConfig, validate

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=CONFIG_PATH, version_base=None):
        cfg = validate(compose("dataset", overrides=SMALL), DatasetConfig)
    again = tmp_path / "again"
    make_dataset(cfg, again)
    for split in ("train", "val"):
        a, b = load_scans(cli_dataset, split), load_scans(again, split)
        for key in KEYS:
            assert torch.equal(a[key], b[key]), (split, key)


def test_val_uses_other_episodes_and_tracks(cli_dataset):
    meta = read_meta(cli_dataset)
    eps = {s: [e for e in meta["episodes"] if e["split"] == s] for s in ("train", "val")}
    assert eps["train"] and eps["val"]
    assert not {e["seed"] for e in eps["train"]} & {e["seed"] for e in eps["val"]}
    assert not {e["track_fingerprint"] for e in eps["train"]} & {e["track_fingerprint"] for e in eps["val"]}
    train_ep, val_ep = load_scans(cli_dataset, "train")["episode"], load_scans(cli_dataset, "val")["episode"]
    assert not set(train_ep.tolist()) & set(val_ep.tolist())


def test_bad_overrides_fail_clearly(tmp_path, monkeypatch, capsys):
    """The entry point itself (in-process: a subprocess costs seconds of imports): exit code 2, one line."""
    from uav_torchrl.cli.dataset import main

    out = tmp_path / "bad"
    for override, message in (("train_scans=0", "train_scans must be >= 1"),
                              ("speed_range=[5.0,1.0]", "speed_range must be [low, high]")):
        monkeypatch.setattr(sys, "argv", ["uav-dataset", override, f"out={out}", f"hydra.run.dir={tmp_path / 'r'}"])
        with pytest.raises(SystemExit) as exc:
            main()
        assert exc.value.code == 2 and message in capsys.readouterr().err
    assert not out.exists()


def test_writer_refuses_existing_and_cleans_up_on_error(tmp_path):
    rays = 8
    scan = dict(points=np.zeros((rays, 3), np.float32), mask=np.zeros(rays, np.int8),
                truth_points=np.zeros((rays, 3), np.float32), truth_labels=-np.ones(rays, np.int64),
                pose=np.array([0, 0, 0, 0, 0, 0, 1], np.float32))
    dest = tmp_path / "ds"
    with pytest.raises(KeyboardInterrupt):
        with ScanWriter(dest, rays, {"train": 2, "val": 1}) as w:
            w.add("train", episode=0, **scan)
            raise KeyboardInterrupt  # Ctrl-C half way: nothing with a valid name is left
    assert not dest.exists() and not list(tmp_path.iterdir())
    with ScanWriter(dest, rays, {"train": 1, "val": 1}) as w:
        w.add("train", episode=0, **scan)
        with pytest.raises(RuntimeError, match="incomplete"):
            w.close({})
        w.add("val", episode=1, **scan)
        w.close({"note": "x"})
    assert read_meta(dest)["note"] == "x" and load_scans(dest, "val")["episode"].tolist() == [1]
    with pytest.raises(FileExistsError, match="overwrite"):
        ScanWriter(dest, rays, {"train": 1, "val": 1})
    with pytest.raises(FileNotFoundError, match="uav-dataset"):
        load_scans(tmp_path, "train")
    with pytest.raises(ValueError, match="split"):
        load_scans(dest, "test")
    json.loads((dest / "meta.json").read_text())


def test_rival_start_offset_drawn_per_episode_inside_the_box(cli_dataset):
    """conf/dataset.yaml draws the rival's start per episode, so the scans see it at many ranges."""
    meta = read_meta(cli_dataset)
    box = meta["rival_offset_box"]
    offsets = [ep["rival_offset"] for ep in meta["episodes"]]
    assert box is not None and len(offsets) >= 2 and None not in offsets
    for off in offsets:
        assert all(lo <= v <= hi for v, (lo, hi) in zip(off, box)), (off, box)
    assert len({tuple(o) for o in offsets}) == len(offsets)  # a fresh draw each episode


@pytest.mark.parametrize("box", [[[1, 2], [0, 1]], [[2, 1], [0, 1], [0, 1]], [[0, 1], [0, 1], [0, "x"]]])
def test_bad_rival_offset_box_is_refused(box):
    from uav_torchrl.data.collect import check_offset_box

    with pytest.raises(ValueError, match="rival_offset_box must be"):
        check_offset_box(box)


def test_a_batch_of_races_records_the_same_format_byte_identical_run_to_run(tmp_path):
    """``num_envs=3``: three races at once, each taking the split's next episode when its own ends."""
    from uav_torchrl.data.collect import record_dataset

    kwargs = dict(env_kwargs={"track": "random"}, seed=5, counts={"train": 40, "val": 12}, every=2,
                  max_episode_steps=20, num_envs=3)
    a = record_dataset(tmp_path / "a", **kwargs)
    record_dataset(tmp_path / "b", **kwargs)
    assert a["counts"] == {"train": 40, "val": 12} and a["num_envs"] == 3
    for split in ("train", "val"):
        x, y = load_scans(tmp_path / "a", split), load_scans(tmp_path / "b", split)
        assert all(torch.equal(x[k], y[k]) for k in KEYS), split
        episodes = [e for e in a["episodes"] if e["split"] == split]
        assert sum(e["scans"] for e in episodes) == a["counts"][split]
        assert set(x["episode"].tolist()) == {e["episode"] for e in episodes if e["scans"]}
        assert len({e["seed"] for e in episodes}) == len(episodes) >= 3  # each race its own episodes
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1, got 0"):
        record_dataset(tmp_path / "c", **{**kwargs, "num_envs": 0})
