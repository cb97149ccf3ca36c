# uav-export: a checkpoint's deterministic policy with its observation chain (voxel -> denoise ->
# segmentation -> features -> heads) as one exported program, with its I/O contract, example inputs and a
# loader that needs torch alone (docs/export.md). Writes into out=DIR.
defaults:
  - export_schema
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none
  - _self_

checkpoint: null
out: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}-export
formats: [pt2, aoti]          # pt2 (torch.export) | aoti (AOTInductor, compiled for this CPU) | onnx
example_steps: 40             # steps recorded from the checkpoint's env: example inputs, and the check
seed: 0

hydra:
  output_subdir: null         # the export folder holds the policy alone
  run:
    dir: ${out}
