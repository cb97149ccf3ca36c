"""``uav-export``: a checkpoint's deterministic policy and its observation chain as one exported program.

    uav-export checkpoint=checkpoints/ppo_pointnet_soccer_easy.pt out=exported/soccer_easy
    uav-export checkpoint=checkpoints/ppo_mlp_scratch.pt out=exported/scratch formats=[pt2,aoti,onnx]

Writes ``policy.pt2`` (``torch.export``), ``policy_aoti_<cpu>.pt2`` (AOTInductor, compiled for this CPU
architecture), ``policy.onnx`` when asked, ``contract.json`` (inputs, frames, ray order, state layout, action
scales, control rate, and each format's largest action difference to the Python policy on the recorded
steps), ``example_inputs.pt`` and ``run_policy.py`` (a loader that needs torch alone).
"""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from .app import CONFIG_PATH, clean_errors
from .schema import ExportConfig, validate


@hydra.main(version_base=None, config_path=CONFIG_PATH, config_name="export")
@clean_errors
def main(cfg: DictConfig) -> None:
    params = validate(cfg, ExportConfig)
    import torch  # torch and the exporter load after the config is known good

    from ..export.write import export_policy

    torch.set_num_threads(1)  # one drone computer's core; also what the latency rows of uav-bench time
    contract = export_policy(params.checkpoint, params.out, list(params.formats), params.example_steps, params.seed)
    print(f"wrote {params.out}: {', '.join(sorted(contract['files'].values()))}")


if __name__ == "__main__":
    main()
