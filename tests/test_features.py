"""PointNetFeatures: the frozen encoder's global feature per frame, and the policy chain that adds it."""

import pytest
import torch
from torchrl.envs import Compose, TransformedEnv
from torchrl.envs.utils import check_env_specs

from transforms import PointNetEncoder, PointNetFeatures, VoxelDownsample, load_pointnet_encoder
from transforms.testing import RandomCloudEnv
from uav_torchrl.envs.pipeline import build_pipeline
from uav_torchrl.models.encoder import policy_pipeline
from uav_torchrl.models.config import ModelParams
from uav_torchrl.params import build


def test_features_in_env_specs_batch_dims_reset_and_values():
    torch.manual_seed(0)
    enc = PointNetEncoder(widths=(16, 32)).eval()
    feats = PointNetFeatures(encoder=enc, in_keys=[("lidar", "points_ds"), ("lidar", "mask_ds")])
    env = TransformedEnv(RandomCloudEnv(n_points=200, batch_size=(3,), seed=1), Compose(VoxelDownsample(0.5, 64), feats))
    check_env_specs(env)
    assert env.observation_spec["lidar", "features"].shape == (3, 32)
    td = env.reset()  # runs on reset too
    with torch.no_grad():
        expected = enc(td["lidar", "points_ds"], td["lidar", "mask_ds"])[0]
    torch.testing.assert_close(td["lidar", "features"], expected)
    assert env.rollout(2)["next", "lidar", "features"].shape == (3, 2, 32)


def test_features_need_an_encoder_or_weights(tmp_path):
    with pytest.raises(ValueError, match="exactly one of encoder= or weights="):
        PointNetFeatures()  # a random frozen encoder would differ in every collector process
    with pytest.raises(ValueError, match="not found"):
        PointNetFeatures(weights=tmp_path / "missing.pt")
    with pytest.raises(ValueError, match="PointNetEncoder"):
        PointNetFeatures(encoder=torch.nn.Linear(3, 3))


@pytest.mark.parametrize("pretrained", ["shipped", "file"])
def test_a_policy_chain_without_segmentation_features_reads_the_pretrained_encoder(pretrained, tmp_path):
    """transforms=raw (no PointSegmentation features): the added stage is the shipped (or given) encoder."""
    from transforms.pointnet import WEIGHTS_DIR

    weights = "shipped" if pretrained == "shipped" else str(WEIGHTS_DIR / "pointnet_encoder.pt")
    model = build(ModelParams, {"encoder": {"pretrained": weights, "points_key": ["lidar", "points_ds"],
                                            "mask_key": ["lidar", "mask_ds"]}}, "model")
    chain = build_pipeline(policy_pipeline([{"name": "VoxelDownsample", "voxel_size": 0.15, "max_points": 512}], model))
    stage, shipped = chain[-1], load_pointnet_encoder().state_dict()
    assert isinstance(stage, PointNetFeatures)
    assert all(torch.equal(v, shipped[k]) for k, v in stage.encoder.state_dict().items())


def test_the_weights_a_run_reads():
    from uav_torchrl.models.encoder import weights_read
    import yaml
    from uav_torchrl.envs.config import CONF_DIR

    full = yaml.safe_load((CONF_DIR / "transforms" / "full.yaml").read_text())["transforms"]
    pointnet = build(ModelParams, {}, "model")
    assert weights_read(policy_pipeline(full, pointnet), pointnet) == {"denoise.pt", "segment.pt", "pointnet_encoder.pt"}
    mlp = build(ModelParams, {"use_features": False}, "model")
    assert weights_read(policy_pipeline([], mlp), mlp) == set()


def test_feature_scale_multiplies_the_features_the_heads_read():
    from tensordict import TensorDict

    from uav_torchrl.models.policy import make_actor_critic

    torch.manual_seed(0)
    _, plain = make_actor_critic(19, build(ModelParams, {}, "model"))
    torch.manual_seed(0)
    _, damped = make_actor_critic(19, build(ModelParams, {"feature_scale": 0.1}, "model"))
    assert plain.state_dict().keys() == damped.state_dict().keys()  # a setting, not a weight
    for p in (*plain.parameters(), *damped.parameters()):  # non-zero feature weights, so features count
        torch.nn.init.normal_(p, std=0.1)
    damped.load_state_dict(plain.state_dict())
    state, features = torch.randn(5, 19), torch.rand(5, 256)
    value = lambda critic, f: critic(TensorDict({"state": state, ("lidar", "features"): f}, [5]))["state_value"]  # noqa: E731
    torch.testing.assert_close(value(damped, features), value(plain, 0.1 * features))
    with pytest.raises(ValueError, match="feature_scale"):
        build(ModelParams, {"feature_scale": 0.0}, "model")


def test_a_trained_encoder_runs_on_the_masked_points_only_with_the_padded_passs_values_and_gradients():
    """The policy's end-to-end encoder (model.encoder.freeze=false) encodes only the kept points: the
    padded masked pass's features and gradients, at a fraction of the cost."""
    from uav_torchrl.models.encoder import _Encode
    from transforms.pointnet import masked_max_pool

    torch.manual_seed(0)
    enc = PointNetEncoder(widths=(16, 32))
    pts, mask = torch.randn(4, 3, 60, 3), torch.rand(4, 3, 60) < 0.2
    mask[0, 0] = False  # a frame without a kept point: zeros
    fast = _Encode(enc)(pts, mask)
    fast.square().sum().backward()
    grads = [p.grad.clone() for p in enc.parameters()]
    enc.zero_grad()
    slow = masked_max_pool(enc.point_features(pts.reshape(-1, 60, 3), mask.reshape(-1, 60))[1], mask.reshape(-1, 60))
    slow.square().sum().backward()
    torch.testing.assert_close(fast, slow.reshape(4, 3, -1))
    assert not fast[0, 0].any()
    for a, p in zip(grads, enc.parameters()):
        torch.testing.assert_close(a, p.grad)
