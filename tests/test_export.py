"""uav-export: the exported program acts as the Python policy on recorded scans, and runs with torch alone."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from transforms.knn import _stable_argsort
from transforms import voxel_downsample, voxel_downsample_exportable
from uav_torchrl.algo.checkpoint import load_policy
from uav_torchrl.export.program import policy_program
from uav_torchrl.export.write import export_policy, record_examples
from uav_torchrl.models.encoder import _Encode
from uav_torchrl.models.config import ModelParams
from uav_torchrl.models.policy import gaussian_head, make_actor_critic
from uav_torchrl.params import build

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "checkpoints" / "ppo_pointnet_soccer_easy.pt"
STATE_ONLY = ROOT / "checkpoints" / "ppo_mlp_scratch.pt"
# torch alone: importing any of these from the loader fails the test
BLOCKED = ("pybullet", "torchrl", "tensordict", "hydra", "omegaconf", "uav_torchrl", "transforms", "gymnasium")


@pytest.mark.parametrize("scale", [1.0, 0.2])  # more voxels than kept points (the hash subsample), and fewer
def test_fixed_shape_voxel_grid_gives_the_transforms_points_bit_for_bit(scale):
    g = torch.Generator().manual_seed(1)
    for seed in range(10):
        points = (torch.rand(768, 3, generator=g) - 0.5) * torch.tensor([60.0, 60.0, 10.0]) * scale
        mask = torch.rand(768, generator=g) < 0.8
        points[~mask] = float("nan")  # what invalid entries hold must not matter
        want, want_mask = voxel_downsample(points[None], mask[None], 0.15, 512, (0.0, 0.0, 0.0), "random", seed)
        got, got_mask = voxel_downsample_exportable(points, mask, 0.15, 512, (0.0, 0.0, 0.0), seed)
        assert torch.equal(got_mask, want_mask[0]) and torch.equal(got, want[0])


def test_comparison_argsort_is_the_stable_argsort():
    x = torch.randint(0, 12, (3, 300), generator=torch.Generator().manual_seed(0)).float()  # many ties
    assert torch.equal(_stable_argsort(x), x.argsort(dim=1, stable=True))


@pytest.fixture(scope="module")
def shipped_export(tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "soccer_easy"
    contract = export_policy(SHIPPED, out, ["pt2"], example_steps=25, log=lambda _: None)
    return out, contract


def test_exported_full_chain_policy_acts_as_the_python_policy_on_recorded_scans(shipped_export):
    out, contract = shipped_export
    assert contract["check"]["pt2"] < 1e-5
    examples = torch.load(out / "example_inputs.pt", weights_only=True)
    assert examples["points"].shape == (25, 768, 3) and examples["mask"].any(dim=1).all()  # it saw the course
    assert examples["action"].abs().max() > 0.1  # the policy flew, not hovered
    program = torch.export.load(out / "policy.pt2").module()
    with torch.no_grad():
        actions = torch.stack([program(examples["points"][t], examples["mask"][t], examples["state"][t])
                               for t in range(25)])
    torch.testing.assert_close(actions, examples["action"], atol=1e-5, rtol=0)


def test_contract_says_what_goes_in_and_out(shipped_export):
    out, _ = shipped_export
    contract = json.loads((out / "contract.json").read_text())
    assert [i["name"] for i in contract["inputs"]] == ["points", "mask", "state"]
    assert len(contract["inputs"][2]["layout"]) == contract["inputs"][2]["shape"][0] == 25
    assert len(contract["lidar"]["directions"]) == 768 and contract["control_hz"] == 20
    assert contract["action"]["max_speed_m_s"] == 15.0
    assert set(contract["files"].values()) <= {p.name for p in out.iterdir()}
    assert not any(p.name.startswith(".export-") for p in out.iterdir())  # the temporary folder is gone


def test_loader_runs_the_export_with_torch_alone(shipped_export):
    out, _ = shipped_export
    code = (f"import sys, runpy\nfor m in {BLOCKED!r}: sys.modules[m] = None\n"
            f"sys.argv = ['run_policy.py', {str(out)!r}]\nrunpy.run_path({str(out / 'run_policy.py')!r}, run_name='__main__')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=out)
    assert proc.returncode == 0, proc.stderr[-2000:]
    worst = float(proc.stdout.split("action")[-1])
    assert worst < 1e-5


def test_state_only_policy_exports_as_a_function_of_the_state(tmp_path):
    contract = export_policy(STATE_ONLY, tmp_path / "out", ["pt2"], example_steps=20, log=lambda _: None)
    assert [i["name"] for i in contract["inputs"]] == ["state"] and contract["lidar"] is None
    assert contract["check"]["pt2"] == 0.0


def _assert_program_acts_as_the_actor(actor, config: dict) -> None:
    """The exported program of ``actor`` gives the actions the Python policy took on 10 steps of its env."""
    program = policy_program(actor.eval(), config)
    examples = record_examples(program, actor, config, steps=10, seed=3)
    with torch.no_grad():
        actions = torch.stack([program(examples["points"][t], examples["mask"][t], examples["state"][t])
                               for t in range(examples["action"].shape[0])])
    torch.testing.assert_close(actions, examples["action"], atol=1e-5, rtol=0)


def test_an_encoder_trained_inside_the_policy_is_exported_with_it():
    """model.encoder.freeze=false: the features come from the actor's own encoder, not from a transform."""
    _, _, config = load_policy(SHIPPED)
    config = {**config, "model": {**config["model"], "encoder": {**config["model"]["encoder"], "freeze": False}}}
    actor, _ = make_actor_critic(25, build(ModelParams, config["model"], "model"))
    (encoder,) = [m for m in actor.modules() if isinstance(m, _Encode)]
    with torch.no_grad():  # an encoder unlike the shipped one, and heads that read its features
        for p in encoder.parameters():
            p.add_(0.05 * torch.randn_like(p))
        gaussian_head(actor).head.net[0].weight.normal_(0, 0.1)
    _assert_program_acts_as_the_actor(actor, config)


def test_a_policy_reading_obstacle_sectors_is_exported_with_the_sectors_stage():
    """transforms=obstacles with model.sectors=9: the program runs the four-class segmentation and
    ObstacleSectors and feeds the heads state, features and sectors as the env's policy did."""
    from omegaconf import OmegaConf

    from uav_torchrl.envs.config import CONF_DIR

    _, _, config = load_policy(SHIPPED)
    chain = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "transforms" / "obstacles.yaml"))["transforms"]
    config = {**config, "transforms": chain, "obstacles": {"kind": "static"},
              "model": {**config["model"], "sectors": 9, "feature_scale": 0.1}}
    actor, _ = make_actor_critic(25, build(ModelParams, config["model"], "model"))
    with torch.no_grad():  # heads that read the features and the sectors
        gaussian_head(actor).head.net[0].weight.normal_(0, 0.1)
    _assert_program_acts_as_the_actor(actor, config)


def test_export_refuses_a_folder_that_holds_one_and_a_bad_format(shipped_export, tmp_path):
    out, _ = shipped_export
    with pytest.raises(FileExistsError, match="already holds an exported policy"):
        export_policy(SHIPPED, out, ["pt2"])
    proc = subprocess.run([sys.executable, "-m", "uav_torchrl.cli.export", f"checkpoint={SHIPPED}",
                           f"out={tmp_path / 'x'}", "formats=[pt2,tflite]"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "formats must be a non-empty list of ['pt2', 'aoti', 'onnx']" in proc.stderr
    assert not (tmp_path / "x" / "contract.json").exists()


@pytest.mark.slow  # ~2 min: AOTInductor compiles the program; ONNX export and ONNX Runtime
def test_aoti_and_onnx_exports_act_as_the_python_policy(tmp_path):
    contract = export_policy(SHIPPED, tmp_path / "out", ["pt2", "aoti", "onnx"], example_steps=25, log=lambda _: None)
    # inductor's and ONNX Runtime's float arithmetic differ in the last bits; the denoiser's k-NN window is
    # a discontinuous function of the points, so a near-tie can swap a neighbour: a looser bound
    assert contract["check"]["aoti"] < 5e-3 and contract["check"]["onnx"] < 5e-2
