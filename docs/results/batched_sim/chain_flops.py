"""Matmul FLOPs per scan of a transform chain on batches of 16 scans (torch ops; the C kernels not counted),
and single-thread linear-layer throughput here. Run from the repository root: python docs/results/batched_sim/chain_flops.py full|obstacles"""
import torch, yaml, time
torch.set_num_threads(1)
from torch.utils.flop_counter import FlopCounterMode
from uav_torchrl.bench.chain_speed import run_chain, scan_batches
from uav_torchrl.envs.pipeline import build_pipeline
import sys
name = sys.argv[1]
stages = build_pipeline(yaml.safe_load(open(f"uav_torchrl/conf/transforms/{name}.yaml"))["transforms"])
batches = scan_batches({"obstacles": {"kind": "mixed"}, "rival": {"enabled": True}} if name == "obstacles" else {}, 10)
run = lambda b: run_chain(stages, b)  # noqa: E731
with FlopCounterMode(display=False) as fc:
    for b in batches: run(b)
total = fc.get_total_flops() / (16 * len(batches))
print(name, f"matmul FLOPs per scan (torch ops only; the C kernels not counted): {total/1e6:.1f} MFLOP")
# single-thread matmul throughput at the chain's shapes
a = torch.randn(4096, 64); w = torch.randn(128, 64)
for _ in range(3): torch.nn.functional.linear(a, w)
t = time.thread_time(); n = 200
for _ in range(n): torch.nn.functional.linear(a, w)
dt = (time.thread_time() - t) / n
print(f"linear 4096x64 -> 128: {2*4096*64*128/dt/1e9:.1f} GFLOP/s")
a = torch.randn(4096, 128); w = torch.randn(256, 128)
t = time.thread_time()
for _ in range(n): torch.nn.functional.linear(a, w)
dt = (time.thread_time() - t) / n
print(f"linear 4096x128 -> 256: {2*4096*128*256/dt/1e9:.1f} GFLOP/s")
