# uav-pretrain: train the denoiser (task=denoise) or the segmentation net (task=segment) on a scan dataset
# written by uav-dataset. Writes the weights (atomically) and <task>_metrics.json to `out` (default: the
# run folder) and prints the command that ships them in transforms/weights/.
#   uav-pretrain task=denoise data=data/scans +params.iterations=1500   (params.* keys are added with +)
defaults:
  - pretrain_schema
  - _self_

task: denoise
data: null                   # required: a dataset directory (uav-dataset ... out=DIR)
seed: 0
out: null
params: {}                   # overrides of the trainer's DEFAULTS, added with +: +params.lr=1e-3

hydra:
  callbacks:
    run_lock: {_target_: uav_torchrl.cli.app.RunFolderLock}  # one run per folder
  run:
    dir: runs/${now:%Y-%m-%d}/${now:%H-%M-%S}-pretrain-${task}
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-pretrain-${task}
    subdir: ${hydra.job.num}
