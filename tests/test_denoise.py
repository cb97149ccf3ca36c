"""ScoreDenoise / score_denoise: TorchRL contract, masks, batch dims, errors; shipped weights; training."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Unbounded
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs

from transforms import ScoreDenoise, ScoreDenoiseNet, VoxelDownsample, score_denoise
from transforms.denoise import WEIGHTS_PATH, knn_graph
from transforms.testing import RandomCloudEnv, scan_grid


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    return ScoreDenoiseNet(k=6, width=16, hidden=32, window=16).eval()


def _cloud(b, m, seed=0, valid=0.8):
    g = torch.Generator().manual_seed(seed)
    pts = torch.randn(b, m, 3, generator=g) * 4 + torch.tensor([8.0, 0.0, 0.0])
    return pts, torch.rand(b, m, generator=g) < valid


def test_in_a_transformed_env_specs_reset_and_batch_dims(net):
    env = TransformedEnv(RandomCloudEnv(n_points=200, batch_size=(2,), seed=1),
                         Compose(VoxelDownsample(0.5, 64), ScoreDenoise(net, steps=2)))
    check_env_specs(env)
    spec = env.observation_spec["lidar", "points_dn"]
    assert isinstance(spec, Unbounded) and spec.shape == (2, 64, 3)
    td = env.reset()
    assert td["lidar", "points_dn"].shape == (2, 64, 3)  # the transform runs on reset too
    roll = env.rollout(3)
    assert roll["next", "lidar", "points_dn"].shape == (2, 3, 64, 3)
    keep = ~roll["next", "lidar", "mask_ds"]
    assert torch.equal(roll["next", "lidar", "points_dn"][keep], roll["next", "lidar", "points_ds"][keep])


def test_masks_respected_and_leading_dims(net):
    pts, mask = _cloud(6, 40)
    out = score_denoise(pts, mask, net, steps=2)
    assert out.shape == pts.shape and out.dtype == pts.dtype
    assert torch.equal(out[~mask], pts[~mask])  # invalid points untouched
    assert not torch.equal(out[mask], pts[mask])
    garbage = pts.clone()
    garbage[~mask] = float("nan")  # invalid points are never neighbours, whatever they hold
    out2 = score_denoise(garbage, mask, net, steps=2)
    torch.testing.assert_close(out2[mask], out[mask])
    nested = score_denoise(pts.view(2, 3, 40, 3), mask.view(2, 3, 40), net, steps=2)
    torch.testing.assert_close(nested.view(6, 40, 3), out)
    single = score_denoise(pts[4], mask[4], net, steps=2)
    torch.testing.assert_close(single, out[4], rtol=1e-5, atol=1e-6)
    assert torch.equal(score_denoise(pts, mask, net, steps=0), pts)
    td = TensorDict({"lidar": {"points_ds": pts, "mask_ds": mask}}, [6])
    torch.testing.assert_close(ScoreDenoise(net, steps=2)(td)["lidar", "points_dn"], out)


@pytest.mark.parametrize("valid_fraction", [0.0, 0.05, 0.6, 1.0])
def test_one_cloud_runs_on_its_valid_points_with_the_batched_result(valid_fraction):
    """A single cloud is denoised on its valid points only (fewer than the k-NN window's minimum: topped up
    with invalid ones); the answer equals the full-size pass that a batch of clouds takes."""
    model = ScoreDenoise.pretrained().model
    pts, mask = scan_grid(valid_fraction, seed=3)
    other, other_mask = scan_grid(0.5, seed=4)
    alone = score_denoise(pts, mask, model)
    batched = score_denoise(torch.cat([pts, other]), torch.cat([mask, other_mask]), model)[:1]
    assert torch.equal(alone, batched)
    assert torch.equal(alone[~mask], pts[~mask])


def test_knn_never_picks_invalid_points():
    pts, mask = _cloud(3, 50, seed=2, valid=0.3)
    for window in (0, 8):
        idx = knn_graph(pts, mask, 6, window)
        ok = torch.gather(mask.unsqueeze(1).expand(-1, 50, -1), 2, idx)
        self_idx = torch.arange(50).view(1, 50, 1)
        assert torch.all(ok | (idx == self_idx))
    exact = knn_graph(pts, torch.ones_like(mask), 4, 0)
    d = torch.cdist(pts, pts).topk(4, largest=False).indices
    assert torch.equal(exact.sort(-1).values, d.sort(-1).values)


@pytest.mark.parametrize("valid_fraction", [0.1, 0.7, 1.0])
def test_numpy_window_search_finds_the_torch_searchs_neighbours(valid_fraction):
    """On the CPU the azimuth-window k-NN runs in numpy; the torch search (taken for inputs that need
    gradients) finds the same neighbour sets."""
    pts = torch.cat([scan_grid(valid_fraction, seed=s)[0] for s in (1, 2)])
    mask = torch.cat([scan_grid(valid_fraction, seed=s)[1] for s in (1, 2)])
    fast = knn_graph(pts, mask, 8, 64)
    slow = knn_graph(pts.clone().requires_grad_(True), mask, 8, 64)
    # the valid points' neighbours (an invalid point's row is never read: its output is its input)
    assert torch.equal(fast.sort(-1).values[mask], slow.sort(-1).values[mask])


def test_k_smallest_selects_what_topk_selects_ties_and_infinities_included():
    from transforms.knn import _k_smallest

    g = torch.Generator().manual_seed(5)
    d = torch.rand(2, 40, 17, generator=g)
    d[0, 3, :12] = float("inf")  # fewer than k finite candidates: the k-th is inf
    d[1, 7, 2:6] = d[1, 7].min()  # a tie at the k-th smallest
    for k in (1, 6):
        values, idx = _k_smallest(d, k)
        ref = d.topk(k, dim=-1, largest=False).values.sort(-1).values
        assert torch.equal(values.sort(-1).values, ref)  # the k smallest values, whichever tied entry was picked
        assert torch.equal(values, d.gather(-1, idx)) and bool((idx.diff(dim=-1) > 0).all())  # ascending indices
    clean = torch.rand(3, 50, 9, generator=g)  # the one-pass case
    values, idx = _k_smallest(clean, 4)
    assert torch.equal(idx, clean.topk(4, dim=-1, largest=False).indices.sort(-1).values)


def test_bad_inputs_raise_clearly(net, tmp_path):
    pts, mask = _cloud(2, 10)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., N, 3\)"):
        score_denoise(pts[..., :2], mask, net)
    with pytest.raises(ValueError, match="mask must have shape"):
        score_denoise(pts, mask[:, :5], net)
    bad = pts.clone()
    bad[0, 0] = float("inf")
    m = mask.clone()
    m[0, 0] = True
    with pytest.raises(ValueError, match="non-finite"):
        score_denoise(bad, m, net)
    with pytest.raises(ValueError, match="ScoreDenoiseNet"):
        score_denoise(pts, mask, model=torch.nn.Linear(3, 3))
    with pytest.raises(ValueError, match="steps"):
        ScoreDenoise(net, steps=-1)
    with pytest.raises(ValueError, match="not found; train one with `uav-pretrain task=denoise`"):
        ScoreDenoise.from_file(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="junk.pt' could not be read"):
        ScoreDenoise.from_file(tmp_path / "junk.pt")
    env = TransformedEnv(RandomCloudEnv(n_points=20), ScoreDenoise(net))  # no points_ds key in the spec
    with pytest.raises(KeyError, match="points_ds"):
        env.observation_spec


def _sim_scans(n=12, seed=5):
    """Fresh scans from the simulator (random track, rival on), as a scan-dataset TensorDict."""
    from uav_torchrl.data.collect import PerturbedBaseline
    from uav_torchrl.envs.gate_race import GateRaceEnv

    env = GateRaceEnv(track="random", rival={"enabled": True, "start_offset": [5.0, 1.0, 0.0]})
    policy = PerturbedBaseline(env, 0.05)
    obs, info = env.reset(seed=seed)
    policy.reset(np.random.default_rng(seed), 8.0)
    rows = []
    for t in range(4 * n):
        if t % 4 == 0:
            rows.append((obs["lidar"]["points"], obs["lidar"]["mask"] != 0, info["truth_points"], info["truth_labels"]))
        obs, _, term, trunc, info = env.step(policy())
        if term or trunc:
            obs, info = env.reset(seed=seed + t + 1)
            policy.reset(np.random.default_rng(seed + t), 8.0)
    env.close()
    cols = [torch.as_tensor(np.stack(c)) for c in zip(*rows)]
    return TensorDict(dict(zip(("points", "mask", "truth_points", "truth_labels"), cols)), [len(rows)])


def test_shipped_weights_reduce_chamfer_on_fresh_scans():
    from uav_torchrl.models.denoise_metrics import chamfer, downsampled_pairs

    assert WEIGHTS_PATH.is_file() and WEIGHTS_PATH.stat().st_size < 1_000_000
    dn = ScoreDenoise.pretrained()
    assert dn.steps >= 1 and isinstance(dn.model, ScoreDenoiseNet)
    p, m, c, cm = downsampled_pairs(_sim_scans())
    keep = (m.sum(1) > 0) & (cm.sum(1) > 0)
    p, m, c, cm = p[keep], m[keep], c[keep], cm[keep]
    td = dn(TensorDict({"lidar": {"points_ds": p, "mask_ds": m}}, [len(p)]))
    before = torch.nanmean(chamfer(p, m, c, cm))
    after = torch.nanmean(chamfer(td["lidar", "points_dn"], m, c, cm))
    assert after < 0.9 * before, (float(before), float(after))


def test_tiny_training_run_lowers_the_loss(tmp_path):
    from uav_torchrl.data import ScanWriter, load_scans
    from uav_torchrl.models.denoise_training import train_denoise

    scans = _sim_scans(n=16, seed=9)
    rays = scans["points"].shape[1]
    with ScanWriter(tmp_path / "ds", rays, {"train": 12, "val": 4}) as w:
        for i in range(16):
            split = "train" if i < 12 else "val"
            w.add(split, scans["points"][i].numpy(), scans["mask"][i].numpy(), scans["truth_points"][i].numpy(),
                  scans["truth_labels"][i].numpy(), np.array([0, 0, 0, 0, 0, 0, 1], np.float32), i // 8)
        w.close({"seed": 9})
    assert len(load_scans(tmp_path / "ds", "val")) == 4
    params = {"iterations": 60, "batch_size": 4, "lr": 3e-3, "log_every": 20,
              "net": {"k": 6, "width": 16, "hidden": 32, "window": 16}}
    metrics = train_denoise(tmp_path / "ds", tmp_path / "out", params, seed=0)
    assert metrics["loss_last"] < metrics["loss_first"]
    loaded = ScoreDenoise.from_file(tmp_path / "out" / "denoise.pt")
    assert loaded.model.config["width"] == 16 and loaded.steps == metrics["best_steps"]
    assert (tmp_path / "out" / "denoise_metrics.json").is_file()
    with pytest.raises(ValueError, match="unknown denoise params"):
        train_denoise(tmp_path / "ds", tmp_path / "out", {"nope": 1}, seed=0)


@pytest.mark.parametrize("layers", [1, 2, 3])
def test_fused_inference_equals_the_reference_forward_and_follows_weight_changes(layers):
    """``denoise`` (inference: scales folded, matmuls fused) gives ``forward``'s points to float rounding,
    for any depth, batch, mask and step schedule; after the weights change (in place, as an optimizer or
    load_state_dict does) it uses the new ones."""
    from transforms.denoise import ScoreDenoiseNet

    torch.manual_seed(layers)
    net, other = ScoreDenoiseNet(layers=layers, window=16).eval(), ScoreDenoiseNet(layers=layers, window=16)
    pts, mask = torch.randn(2, 90, 3) * 6, torch.rand(2, 90) < 0.8
    pts = torch.where(mask.unsqueeze(-1), pts, 0.0)
    with torch.no_grad():
        for steps, size, decay in [(1, 1.0, 1.0), (3, 0.7, 0.5)]:
            torch.testing.assert_close(net.denoise(pts, mask, steps, size, decay), net(pts, mask, steps, size, decay),
                                       rtol=1e-5, atol=1e-5)
        before = net.denoise(pts, mask)
        net.load_state_dict(other.state_dict())
        after = net.denoise(pts, mask)
        assert not torch.allclose(before, after)
        torch.testing.assert_close(after, net(pts, mask), rtol=1e-5, atol=1e-5)


def test_keyed_k_smallest_positions_equal_the_float_selection():
    """The numpy window search's int64-key selection picks what ``_k_smallest`` picks (ties: the lower position)."""
    from transforms.knn import _k_smallest, _k_smallest_positions

    g = torch.Generator().manual_seed(5)
    d = torch.rand(300, 65, generator=g).square()
    d[:, 40] = 0.0  # a zero in every row
    assert torch.equal(torch.from_numpy(_k_smallest_positions(d.numpy(), 8)), _k_smallest(d, 8)[1])
    tied = torch.tensor([[3.0, 1.0, 1.0, 1.0, 2.0]])
    assert _k_smallest_positions(tied.numpy(), 2).tolist() == [[1, 2]]
    wide = torch.rand(4, 300, generator=g)  # positions need more than 8 bits
    assert torch.equal(torch.from_numpy(_k_smallest_positions(wide.numpy(), 5)), _k_smallest(wide, 5)[1])
