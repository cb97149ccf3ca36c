"""Interleaved A/B of the segmentation head on a batch: its rows only (this code) against padded per cloud
(8b15191), on 20 batches of 16 scans; prints ms per scan and whether the labels are equal.
Run from the repository root: python docs/results/batched_sim/ab_segmentation_head_rows.py obstacles|full"""
import torch, yaml, time, sys, subprocess, textwrap, statistics
torch.set_num_threads(1)
import transforms.segnet as sn
from uav_torchrl.bench.chain_speed import run_chain, scan_batches
from uav_torchrl.envs.pipeline import build_pipeline
old_src = subprocess.run(["git", "show", "8b15191:transforms/segnet.py"], capture_output=True, text=True).stdout
cls = sn.PointSegNet
ns = dict(vars(sn))
body = old_src[old_src.index("    def predict_compact"):old_src.index("    def kept_features_compact")]
head = old_src[old_src.index("    def _head(self"):old_src.index("    def _screen(self")]
exec(textwrap.dedent(body), ns); exec(textwrap.dedent(head).replace("def _head(", "def _old_head("), ns)
old_pc = ns["predict_compact"]; ns_head = ns["_old_head"]
new_pc = cls.predict_compact
def old_predict_compact(self, points, mask):
    saved = cls._head; cls._head = ns_head
    try: return old_pc(self, points, mask)
    finally: cls._head = saved
name = sys.argv[1]
stages = build_pipeline(yaml.safe_load(open(f"uav_torchrl/conf/transforms/{name}.yaml"))["transforms"])
batches = scan_batches({"obstacles": {"kind": "mixed"}, "rival": {"enabled": True}} if name == "obstacles" else {}, 20)
run = lambda b: run_chain(stages, b)  # noqa: E731
res = {"new": [], "old": []}
for rep in range(4):
    for label, fn in (("new", new_pc), ("old", old_predict_compact)) if rep % 2 == 0 else (("old", old_predict_compact), ("new", new_pc)):
        cls.predict_compact = fn
        t = time.thread_time()
        for b in batches: run(b)
        res[label].append((time.thread_time() - t) * 1e3 / (16 * len(batches)))
cls.predict_compact = new_pc
a = [run(b)["lidar", "labels"] for b in batches]; cls.predict_compact = old_predict_compact; b_ = [run(b)["lidar", "labels"] for b in batches]
print(name, "new", [round(x, 3) for x in res["new"]], "old", [round(x, 3) for x in res["old"]],
      "ratio of medians", round(statistics.median(res["old"]) / statistics.median(res["new"]), 3), "labels equal", all(torch.equal(x, y) for x, y in zip(a, b_)))
