- experiment=scratch
- model=mlp
- transforms=none
- seed=0
- env.state_frame=heading
- 'train.eval_env={spawn: start, time_limit_s: 60.0}'
- 'model.std={init: 0.15, step: 0.025, every_frames: 250000, floor: 0.05, learned:
  false}'
- reward.time=0.5
- collector.frames_per_batch=4096
