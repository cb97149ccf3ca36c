"""PointNet encoder, PointSegmentation transform, shipped weights, and the segmentation trainer."""

from __future__ import annotations

import dataclasses
import pickle

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Binary, Categorical, Unbounded
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.transforms import Transform
from torchrl.envs.utils import check_env_specs

import transforms
from transforms import PointNetEncoder, PointSegmentation, VoxelDownsample, load_pointnet_encoder, segment_points
from transforms.pointnet import WEIGHTS_DIR
from transforms.segnet import PointSegNet
from transforms.testing import RandomCloudEnv


def small_net(seed=0) -> PointSegNet:
    torch.manual_seed(seed)
    return PointSegNet(PointNetEncoder(widths=(16, 32, 64)), (32, 16)).eval()


# ---- encoder --------------------------------------------------------------------------------------------
def test_encoder_masked_max_pool_ignores_invalid_points():
    enc = PointNetEncoder().eval()
    pts = torch.randn(2, 3, 100, 3) * 5
    mask = torch.rand(2, 3, 100) < 0.6
    g, local = enc(pts, mask)
    assert g.shape == (2, 3, 256) and local.shape == (2, 3, 100, 64)
    other = torch.where(mask.unsqueeze(-1), pts, torch.randn_like(pts) * 100)
    other[~mask] = float("nan")  # invalid points may hold anything, NaN included
    g2, local2 = enc(other, mask)
    torch.testing.assert_close(g, g2)
    torch.testing.assert_close(local, local2)
    assert torch.equal(local2[~mask], torch.zeros_like(local2[~mask]))


def test_encoder_permutation_invariant_and_empty_cloud_gives_zeros():
    enc = PointNetEncoder(tnet=True).eval()
    pts, mask = torch.randn(4, 64, 3), torch.rand(4, 64) < 0.7
    mask[3] = False
    g, local = enc(pts, mask)
    perm = torch.randperm(64)
    gp, localp = enc(pts[:, perm], mask[:, perm])
    torch.testing.assert_close(g, gp, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(local[:, perm], localp, rtol=1e-5, atol=1e-6)
    assert torch.isfinite(g).all() and torch.equal(g[3], torch.zeros(256))
    assert PointNetEncoder(widths=(8, 4))(pts)[0].shape == (4, 4)  # mask=None: all valid


@pytest.mark.parametrize("batch", [(1,), (5,), (2, 3), (0,)])
def test_global_features_on_the_valid_points_only_equal_the_full_pass(batch):
    enc = load_pointnet_encoder()  # no T-Net: each point's features depend on that point alone
    pts, mask = torch.randn(*batch, 512, 3) * 5, torch.rand(*batch, 512) < 0.2
    pts[~mask] = float("nan")  # invalid entries may hold anything
    if mask.numel() and mask.shape[0] > 1:
        mask.view(-1, 512)[1] = False  # a cloud without a kept point gives zeros
    with torch.no_grad():
        full, compact = enc(pts, mask)[0], enc.global_features(pts, mask)
    assert compact.shape == (*batch, 256)
    torch.testing.assert_close(compact, full, rtol=1e-5, atol=1e-6)
    tnet = PointNetEncoder(tnet=True).eval()  # the T-Net mixes points: the full pass, same answer
    torch.testing.assert_close(tnet.global_features(pts, mask), tnet(pts, mask)[0])


def test_one_cloud_is_labelled_on_its_valid_points_like_a_batch():
    model = PointSegmentation.pretrained().model
    g = torch.Generator().manual_seed(0)
    pts, mask = torch.randn(2, 512, 3, generator=g) * 6, torch.rand(2, 512, generator=g) < 0.4
    alone = segment_points(pts[:1], mask[:1], model, return_features=True)
    batched = segment_points(pts, mask, model, return_features=True)
    assert torch.equal(alone[0], batched[0][:1]) and torch.equal(alone[1], batched[1][:1])
    torch.testing.assert_close(alone[2], batched[2][:1])
    assert not alone[0][~mask[:1]].any()  # invalid points keep label 0
    empty = segment_points(pts[:1], torch.zeros(1, 512, dtype=torch.bool), model, return_features=True)
    assert not empty[0].any() and not empty[1].any() and not empty[2].any()  # a scan that saw nothing


def test_encoder_bad_input_raises():
    enc = PointNetEncoder()
    with pytest.raises(ValueError, match=r"\(\.\.\., N, 3\)"):
        enc(torch.randn(10, 2))
    with pytest.raises(ValueError, match="non-finite"):
        enc(torch.tensor([[0.0, float("inf"), 1.0]]), torch.tensor([True]))
    with pytest.raises(ValueError, match="widths"):
        PointNetEncoder(widths=())


def test_segnet_with_local_moments_is_equivariant_and_ignores_invalid_points():
    torch.manual_seed(0)
    net = PointSegNet(PointNetEncoder(widths=(16, 32)), (16,), moments=(1.0, 3.0)).eval()
    pts, mask = torch.randn(2, 50, 3) * 2, torch.rand(2, 50) < 0.8
    with torch.no_grad():
        logits = net(pts, mask)[0]
        perm = torch.randperm(50)
        torch.testing.assert_close(net(pts[:, perm], mask[:, perm])[0], logits[:, perm], rtol=1e-4, atol=1e-5)
        other = torch.where(mask.unsqueeze(-1), pts, torch.full_like(pts, float("nan")))
        torch.testing.assert_close(net(other, mask)[0][mask], logits[mask])


# ---- segment_points and the transform -------------------------------------------------------------------
def test_segment_points_shapes_invalid_label_and_keep():
    net = small_net()
    pts, mask = torch.randn(2, 5, 40, 3) * 4, torch.rand(2, 5, 40) < 0.5
    labels, keep, feats = segment_points(pts, mask, net, keep_classes=(0, 1, 2), return_features=True)
    assert labels.shape == (2, 5, 40) and labels.dtype == torch.int64 and keep.dtype == torch.bool
    assert torch.equal(keep, mask)  # every class kept -> keep == validity
    assert (labels[~mask] == 0).all() and labels.max() < 3
    assert feats.shape == (2, 5, 64)
    labels1, keep1 = segment_points(pts, mask, net)
    assert torch.equal(keep1, mask & (labels1 > 0)) and torch.equal(labels1, labels)


def test_transform_in_env_specs_batch_dims_and_reset():
    net = small_net()
    seg = PointSegmentation(model=net, out_keys=[("lidar", "labels"), ("lidar", "keep"), ("lidar", "features")])
    env = TransformedEnv(RandomCloudEnv(n_points=200, batch_size=(3,), seed=1), Compose(VoxelDownsample(0.5, 64), seg))
    check_env_specs(env)
    spec = env.observation_spec
    assert isinstance(spec["lidar", "labels"], Categorical) and spec["lidar", "labels"].shape == (3, 64)
    assert isinstance(spec["lidar", "keep"], Binary) and spec["lidar", "keep"].dtype == torch.bool
    assert isinstance(spec["lidar", "features"], Unbounded) and spec["lidar", "features"].shape == (3, 64)
    td = env.reset()  # runs on reset too (Transform._reset is a no-op upstream)
    assert td["lidar", "labels"].shape == (3, 64) and td["lidar", "features"].shape == (3, 64)
    assert not (td["lidar", "keep"] & ~td["lidar", "mask_ds"]).any()
    roll = env.rollout(3)
    assert roll["next", "lidar", "labels"].shape == (3, 3, 64)


def test_transform_contract_exports_pickle():
    for name in ("PointSegmentation", "PointNetEncoder", "segment_points", "load_pointnet_encoder"):
        assert name in transforms.__all__
    assert issubclass(PointSegmentation, Transform) and PointSegmentation._reset is not Transform._reset
    assert "In:" in PointSegmentation.__doc__ and "Out:" in PointSegmentation.__doc__
    seg = PointSegmentation(model=small_net())
    copy = pickle.loads(pickle.dumps(seg))
    td = TensorDict({"lidar": {"points_ds": torch.randn(2, 30, 3), "mask_ds": torch.ones(2, 30, dtype=torch.bool)}}, [2])
    assert torch.equal(seg(td.clone())["lidar", "labels"], copy(td.clone())["lidar", "labels"])


def test_bad_arguments_and_inputs_raise(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        PointSegmentation(weights=tmp_path / "missing.pt")
    with pytest.raises(ValueError, match="not found"):
        load_pointnet_encoder(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="could not be read"):
        PointSegmentation(weights=tmp_path / "junk.pt")
    with pytest.raises(ValueError, match="exactly one"):
        PointSegmentation()
    with pytest.raises(ValueError, match="keep_classes"):
        PointSegmentation(model=small_net(), keep_classes=(5,))
    seg = PointSegmentation(model=small_net())
    bad = TensorDict({"lidar": {"points_ds": torch.randn(2, 30, 2), "mask_ds": torch.ones(2, 30, dtype=torch.bool)}}, [2])
    with pytest.raises(ValueError, match=r"\(\.\.\., N, 3\)"):
        seg(bad)
    pts = torch.randn(30, 3)
    pts[4, 1] = float("nan")
    with pytest.raises(ValueError, match="non-finite"):
        segment_points(pts, torch.ones(30, dtype=torch.bool), small_net())
    with pytest.raises(ValueError, match="mask must have shape"):
        segment_points(torch.randn(30, 3), torch.ones(29, dtype=torch.bool), small_net())


# ---- shipped weights on freshly simulated scans ---------------------------------------------------------
def simulated_scans(n_scans=24, every=3, seed=11):
    from uav_torchrl.envs.baseline import BaselinePolicy
    from uav_torchrl.envs.gate_race import GateRaceEnv

    env = GateRaceEnv(track="soccer_easy", rival={"enabled": True, "start_offset": (6.0, 0.5, 0.3)})
    env.rival_params = dataclasses.replace(env.rival_params, max_speed=7.0)  # the rival flies ahead, slower
    pts, msk, lab = [], [], []
    obs, info = env.reset(seed=seed)
    env.rival_params = dataclasses.replace(env.rival_params, max_speed=10.0)
    policy = BaselinePolicy(env)
    policy.reset()
    for step in range(n_scans * every):
        if step % every == 0:
            pts.append(obs["lidar"]["points"])
            msk.append(obs["lidar"]["mask"] != 0)
            lab.append(info["truth_labels"])
        obs, _, term, trunc, info = env.step(policy())
        if term or trunc:
            break
    env.close()
    return tuple(torch.as_tensor(np.stack(a)) for a in (pts, msk, lab))


def test_shipped_weights_label_simulated_scans():
    assert (WEIGHTS_DIR / "segment.pt").stat().st_size <= 2_000_000
    assert (WEIGHTS_DIR / "pointnet_encoder.pt").stat().st_size <= 2_000_000
    seg = PointSegmentation.pretrained(out_keys=[("lidar", "labels"), ("lidar", "keep"), ("lidar", "features")])
    meta = seg.model.meta
    enc = load_pointnet_encoder()
    for a, b in zip(enc.state_dict().values(), seg.model.encoder.state_dict().values()):
        assert torch.equal(a, b)  # the encoder file is the segmentation net's encoder
    pts, msk, truth = simulated_scans()
    raw = TensorDict({"lidar": {"points": pts, "mask": msk}}, [len(pts)])
    td = seg(VoxelDownsample(meta["voxel_size"], meta["num_points"], subsample="random")(raw))
    # label each raw return by its voxel's prediction: nearest centroid
    ds, dmask = td["lidar", "points_ds"], td["lidar", "mask_ds"]
    dist = torch.cdist(pts, ds).masked_fill(~dmask.unsqueeze(1), float("inf"))
    pred = td["lidar", "labels"].gather(1, dist.argmin(-1))
    valid = msk & (truth >= 0)
    gate_t, gate_p = (truth == 1) & valid, (pred == 1) & valid
    iou = (gate_t & gate_p).sum() / (gate_t | gate_p).sum()
    chance = gate_t.sum() / valid.sum()  # IoU of labelling everything "gate"
    assert gate_t.sum() > 50, "the test flight saw too few gate points"
    assert iou > max(0.75, 3 * chance), f"gate IoU {iou:.3f} (chance {chance:.3f})"  # shipped: ~0.95
    drone_t, drone_p = (truth == 2) & valid, (pred == 2) & valid
    assert drone_t.sum() > 20, "the test flight saw too few drone points"
    assert (drone_t & drone_p).sum() / (drone_t | drone_p).sum() > 0.5  # shipped: ~0.95
    assert td["lidar", "features"].shape == (len(pts), enc.out_dim)


def test_a_batch_of_simulated_scans_is_labelled_as_each_scan_alone():
    """The batched path (all clouds' valid points in one pass, the screen and full head across the batch)
    against the one-cloud path the env step takes: the same labels, features to float rounding."""
    seg = PointSegmentation.pretrained(out_keys=[("lidar", "labels"), ("lidar", "keep"), ("lidar", "features")])
    pts, msk, _ = simulated_scans()
    raw = TensorDict({"lidar": {"points": pts, "mask": msk}}, [len(pts)])
    down = VoxelDownsample(seg.model.meta["voxel_size"], seg.model.meta["num_points"], subsample="random")(raw)
    batch = seg(down.clone())
    for i in range(len(pts)):
        alone = seg(down[i].clone())
        assert torch.equal(alone["lidar", "labels"], batch["lidar", "labels"][i])
        assert torch.equal(alone["lidar", "keep"], batch["lidar", "keep"][i])
        torch.testing.assert_close(alone["lidar", "features"], batch["lidar", "features"][i], atol=1e-5, rtol=1e-5)
    assert batch["lidar", "keep"].any(-1).sum() >= len(pts) // 2  # most scans keep gate or drone points


# ---- training -------------------------------------------------------------------------------------------
def tiny_dataset(path, rays=256, counts=(24, 8), obstacle=False):
    """Ground plane (0), a box (1) and a small cluster (2) per scan, in the load_scans format."""
    from uav_torchrl.data.scans import ScanWriter

    g = torch.Generator().manual_seed(0)
    with ScanWriter(path, rays=rays, counts={"train": counts[0], "val": counts[1]}) as w:
        for split, n in zip(("train", "val"), counts):
            for i in range(n):
                p = torch.rand(rays, 3, generator=g) * torch.tensor([20.0, 20.0, 0.0]) + torch.tensor([1.0, -10.0, -1.5])
                lab = torch.zeros(rays, dtype=torch.int64)
                box = torch.rand(3, generator=g) * 6 + torch.tensor([4.0, -3.0, 0.0])
                p[:96] = box + torch.rand(96, 3, generator=g) * torch.tensor([0.2, 1.6, 1.6])
                lab[:96] = 1
                p[96:112] = box + torch.tensor([0.0, 3.0, 0.5]) + torch.rand(16, 3, generator=g) * 0.3
                lab[96:112] = 2
                if obstacle:  # a pillar beside the box (truth label 3)
                    p[112:160] = box + torch.tensor([1.0, -3.0, 0.0]) + torch.rand(48, 3, generator=g) * torch.tensor([0.6, 0.6, 3.0])
                    lab[112:160] = 3
                mask = torch.rand(rays, generator=g) < 0.95
                lab = torch.where(mask, lab, -1)
                p = torch.where(mask.unsqueeze(-1), p, 0.0)
                w.add(split, p.numpy(), mask.numpy(), p.numpy(), lab.numpy(), np.zeros(7, np.float32), i)
        w.close({"seed": 0})
    return path


def test_tiny_training_lowers_loss_and_writes_loadable_weights(tmp_path):
    from uav_torchrl.models.segmentation_training import train_segmentation

    data = tiny_dataset(tmp_path / "scans")
    params = {"epochs": 4, "lr": 3e-3, "batch_size": 8, "num_points": 128, "voxel_size": 0.2,
              "widths": (16, 32, 64), "head_widths": (32, 16)}
    m = train_segmentation(data, tmp_path / "out", params, seed=0)
    assert m["train_loss"][-1] < m["train_loss"][0]
    for key in ("background_iou", "gate_iou", "drone_iou", "miou"):
        assert 0.0 <= m[key] <= 1.0
    assert 0.0 <= m["ground_removal"]["object_iou"] <= 1.0
    seg = PointSegmentation(weights=tmp_path / "out" / "segment.pt")
    assert seg.model.meta["voxel_size"] == 0.2 and seg.model.encoder.widths == (16, 32, 64)
    assert load_pointnet_encoder(tmp_path / "out" / "pointnet_encoder.pt").out_dim == 64
    assert not list((tmp_path / "out").glob(".*tmp"))  # atomic writes leave no temp file
    with pytest.raises(ValueError, match="unknown segmentation params"):
        train_segmentation(data, tmp_path / "out", {"epoch": 1})


def test_fine_tuning_with_a_frozen_encoder_keeps_the_encoder_file(tmp_path):
    from uav_torchrl.models.segmentation_training import train_segmentation

    data, more = tiny_dataset(tmp_path / "a"), tiny_dataset(tmp_path / "b")
    small = {"epochs": 1, "batch_size": 8, "num_points": 128, "voxel_size": 0.2, "widths": (16, 32, 64),
             "head_widths": (32, 16)}
    train_segmentation(data, tmp_path / "first", small, seed=0)
    first = tmp_path / "first" / "segment.pt"
    tuned = train_segmentation(data, tmp_path / "tuned", {**small, "init": str(first), "freeze_encoder": True,
                                                          "extra_train": [str(more)], "drone_repeat": 3}, seed=1)
    assert tuned["n_train"] == 48 and tuned["scans_per_epoch"] == 48 + 2 * tuned["train_drone_scans"]
    assert not (tmp_path / "tuned" / "pointnet_encoder.pt").exists()  # the policy's encoder file stays the shipped one
    encoder = load_pointnet_encoder(tmp_path / "first" / "pointnet_encoder.pt").state_dict()
    old, new = PointSegmentation(weights=first).model, PointSegmentation(weights=tmp_path / "tuned" / "segment.pt").model
    assert all(torch.equal(encoder[k], v) for k, v in new.encoder.state_dict().items())
    assert not torch.equal(old.out.weight, new.out.weight)
    with pytest.raises(ValueError, match="drone_repeat"):
        train_segmentation(data, tmp_path / "bad", {**small, "drone_repeat": 0})
    with pytest.raises(ValueError, match="not found"):
        train_segmentation(data, tmp_path / "bad", {**small, "init": str(tmp_path / "missing.pt")})
    with pytest.raises(FileNotFoundError, match="extra_train"):
        train_segmentation(data, tmp_path / "bad", {**small, "extra_train": [str(tmp_path / "nowhere")]})


def test_an_obstacle_class_is_learned_from_a_three_class_init_and_scored_per_distance(tmp_path):
    from uav_torchrl.models.segmentation_training import train_segmentation

    plain, with_obstacles = tiny_dataset(tmp_path / "a"), tiny_dataset(tmp_path / "b", obstacle=True)
    small = {"epochs": 1, "batch_size": 8, "num_points": 128, "voxel_size": 0.2, "widths": (16, 32, 64),
             "head_widths": (32, 16)}
    three = train_segmentation(plain, tmp_path / "three", small, seed=0)
    assert "obstacle_iou" not in three and set(three["iou_by_distance"]["0-5 m"]) >= {"background", "gate", "drone"}
    first = tmp_path / "three" / "segment.pt"
    four = {**small, "epochs": 6, "lr": 3e-3, "init": str(first), "freeze_encoder": True,
            "classes": ["background", "gate", "drone", "obstacle"]}
    m = train_segmentation(with_obstacles, tmp_path / "four", four, seed=1)
    assert m["val_points_per_class"]["obstacle"] > 0 and 0.0 < m["obstacle_iou"] <= 1.0
    assert sum(b["points"]["obstacle"] for b in m["iou_by_distance"].values()) == m["val_points_per_class"]["obstacle"]
    old = PointSegmentation(weights=first).model
    new = PointSegmentation(weights=tmp_path / "four" / "segment.pt", keep_classes=(1, 2, 3)).model
    assert new.num_classes == 4 and new.meta["classes"][3] == "obstacle"
    assert all(torch.equal(old.encoder.state_dict()[k], v) for k, v in new.encoder.state_dict().items())
    # the same data scored by a three-class net counts the obstacle as background (nothing to learn it from)
    as_background = train_segmentation(with_obstacles, tmp_path / "bg", small, seed=0)
    assert "obstacle" not in as_background["val_points_per_class"]
    with pytest.raises(ValueError, match="classes must be the first 2 to 4 of"):
        train_segmentation(plain, tmp_path / "bad", {**small, "classes": ["gate", "drone"]})


def test_uav_pretrain_cli_lists_the_files_to_ship(tmp_path):
    """uav-pretrain task=segment end to end; fine-tuning with a frozen encoder ships segment.pt alone."""
    import subprocess
    import sys

    data = tiny_dataset(tmp_path / "scans")
    small = ["+params.epochs=1", "+params.batch_size=8", "+params.num_points=128", "+params.voxel_size=0.2",
             "+params.widths=[16,32,64]", "+params.head_widths=[32,16]"]

    def pretrain(out, *extra):
        proc = subprocess.run([sys.executable, "-m", "uav_torchrl.cli.pretrain", "task=segment", f"data={data}",
                               f"out={out}", *small, *extra, f"hydra.run.dir={tmp_path / 'run'}"],
                              cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        return next(line for line in proc.stdout.splitlines() if line.startswith("to ship them: cp "))

    first = pretrain(tmp_path / "a")
    assert "segment.pt" in first and "pointnet_encoder.pt" in first
    tuned = pretrain(tmp_path / "b", f"+params.init={tmp_path / 'a' / 'segment.pt'}", "+params.freeze_encoder=true")
    assert "segment.pt" in tuned and "pointnet_encoder.pt" not in tuned


@pytest.mark.slow
def test_segmentation_table_on_tiny_dataset(tmp_path):
    from uav_torchrl.bench.segmentation_quality import format_table, segmentation_table

    rows = segmentation_table(tiny_dataset(tmp_path / "scans"), repeats=3)
    assert [r["name"] for r in rows] == ["PointSegmentation", "GroundRemoval"]
    assert all(r["ms_per_scan"] > 0 for r in rows) and "gate_iou" in format_table(rows)


# ---- the per-step speed options: a screen head and an early global layer ---------------------------------
def screened_net(seed=0) -> PointSegNet:
    torch.manual_seed(seed)
    net = PointSegNet(PointNetEncoder(widths=(16, 32, 64)), (32, 16), moments=(1.0, 3.0), global_layer=1,
                      screen_width=8).eval()
    return net


def test_local_moments_of_a_few_queries_equal_the_full_pass():
    from transforms.segnet import local_moments

    g = torch.Generator().manual_seed(1)
    pts, mask = torch.randn(2, 80, 3, generator=g) * 3, torch.rand(2, 80, generator=g) < 0.8
    pts = torch.where(mask.unsqueeze(-1), pts, 0.0)
    full = local_moments(pts, mask, (1.0, 3.0))
    some = local_moments(pts, mask, (1.0, 3.0), queries=pts[:, 10:25])
    torch.testing.assert_close(some, full[:, 10:25], rtol=1e-5, atol=1e-5)


def test_screened_one_cloud_labels_equal_the_dense_pass_and_features_are_the_full_encoders():
    """With a screen, one cloud runs the full head on the screen's points only: the same labels as the dense
    batched pass; with global_layer < last, the policy features still come from the LAST encoder layer,
    run on the kept points alone: what PointNetFeatures gives with the same encoder."""
    from transforms import PointNetFeatures

    net = screened_net()
    g = torch.Generator().manual_seed(2)
    pts, mask = torch.randn(3, 200, 3, generator=g) * 5, torch.rand(3, 200, generator=g) < 0.7
    with torch.no_grad():
        out = net.outputs(pts, mask)
    net.screen_threshold = float(out["screen"][mask].median())  # a screen that passes half the points
    passed = (out["screen"] > net.screen_threshold) & mask
    assert 0 < int(passed.sum()) < int(mask.sum())  # the screen drops some points and passes others
    dense = torch.where(passed, out["logits"].argmax(-1), 0)
    labels, keep, feats = segment_points(pts, mask, net, keep_classes=(0, 1, 2), return_features=True)
    assert torch.equal(labels, dense) and torch.equal(keep, mask)  # every class kept: keep == validity
    for i in range(3):
        one = segment_points(pts[i : i + 1], mask[i : i + 1], net, keep_classes=(1, 2), return_features=True)
        assert torch.equal(one[0], dense[i : i + 1])
        expect = PointNetFeatures(encoder=net.encoder)._call(
            TensorDict({("lidar", "points_ds"): pts[i : i + 1], ("lidar", "keep"): one[1]}, [1]))["lidar", "features"]
        torch.testing.assert_close(one[2], expect, rtol=1e-5, atol=1e-6)
    assert feats.shape == (3, 64)


def test_screen_and_global_layer_round_trip_through_the_weights_file(tmp_path):
    from transforms import save_weights
    from transforms.segmentation import load_segmentation_model

    net = screened_net()
    net.screen_threshold = -0.25
    save_weights(net, "segment", tmp_path / "segment.pt", {"voxel_size": 0.15})
    back = load_segmentation_model(tmp_path / "segment.pt")
    assert (back.global_layer, back.screen_width, back.screen_threshold) == (1, 8, -0.25)
    pts, mask = torch.randn(1, 64, 3) * 4, torch.ones(1, 64, dtype=torch.bool)
    assert torch.equal(segment_points(pts, mask, back)[0], segment_points(pts, mask, net)[0])
    with pytest.raises(ValueError, match="global_layer"):
        PointSegNet(PointNetEncoder(widths=(16, 32)), global_layer=2)
    with pytest.raises(ValueError, match="screen_width"):
        PointSegNet(PointNetEncoder(widths=(16, 32)), screen_width=-1)


def test_one_cloud_local_moments_in_numpy_equal_the_batched_torch_pass():
    """One cloud's moments (the per-step path, in numpy) equal those the batched torch pass gives it."""
    from transforms.segnet import local_moments

    g = torch.Generator().manual_seed(3)
    pts, mask = torch.randn(2, 120, 3, generator=g) * 4, torch.rand(2, 120, generator=g) < 0.75
    pts = torch.where(mask.unsqueeze(-1), pts, 0.0)
    batched = local_moments(pts, mask, (1.0, 3.0), queries=pts[:, 7:30])
    one = local_moments(pts[:1], mask[:1], (1.0, 3.0), queries=pts[:1, 7:30])
    torch.testing.assert_close(one, batched[:1], rtol=1e-5, atol=1e-5)
    full_one = local_moments(pts[1:, mask[1]], None, (0.5,))
    torch.testing.assert_close(full_one, local_moments(pts, mask, (0.5,))[1:, mask[1]], rtol=1e-5, atol=1e-5)

