# @package collector
# MultiSyncCollector: one env per worker process; 2 workers fill this 2-core machine.
kind: multi_sync
total_frames: 3000000
frames_per_batch: 8192
workers: 2
envs_per_worker: 1            # races per process, one batch in one PyBullet world (1: one unbatched env)
ray_num_cpus: null
reset_each_batch: false       # true (with kind=sync): resumed runs reproduce batches exactly
worker_timeout_s: 600.0       # no batch for this long (a hung worker) or a dead worker: the run stops with an error
