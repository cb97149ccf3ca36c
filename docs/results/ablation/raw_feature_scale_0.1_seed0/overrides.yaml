- seed=0
- transforms=raw
- model.feature_scale=0.1
- collector.total_frames=32768
# then resumed: uav-train seed=0 transforms=raw model.feature_scale=0.1 collector.total_frames=65536 resume=RUN/checkpoints/last.pt hydra.run.dir=RUN
