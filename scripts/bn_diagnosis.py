#!/usr/bin/env python3
"""BatchNorm diagnosis of trained grid policies (docs/policy.md).

    python scripts/bn_diagnosis.py --data DATASET CKPT [CKPT ...]

For each checkpoint, on every 3rd frame of the dataset's validation split: how far the first
BatchNorm's running mean is from the features' true mean (in standard deviations), and the
predictions in eval mode, with the batch statistics of the whole held-out set, and in eval mode
after recalibrating over 2,000 training frames (MSE, mean ω for goals > 10° left, how often the
sign of ω is right). One JSON line per checkpoint.
"""
import argparse, copy, json, sys
import numpy as np, torch
ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
ap.add_argument("--data", required=True)
ap.add_argument("checkpoints", nargs="+")
args = ap.parse_args()
torch.set_num_threads(1)
from stereonav.policy.checkpoint import load_checkpoint
from stereonav.datasets.grid_dataset import GridDataset
from stereonav.train.trainer import recalibrate_batchnorm
val = GridDataset(args.data, "val"); tr = GridDataset(args.data, "train")
idx = list(range(0, len(val), 3))
def batch(ds, ii):
    items = [ds[i] for i in ii]
    return {k: torch.stack([it[k] for it in items]) for k in items[0]}
B = batch(val, idx)
y = B["action"]; s = B["goal"][:, 2]; left = s > np.sin(np.radians(10)); right = s < -np.sin(np.radians(10))
def rep(name, pr):
    return dict(name=name, mse=float(((pr - y) ** 2).mean()), w_left=float(pr[left, 1].mean()), w_left_label=float(y[left, 1].mean()),
                sign_left=float((pr[left, 1] > 0).float().mean()), sign_right=float((pr[right, 1] < 0).float().mean()))
out = []
for path in args.checkpoints:
    m, _, _ = load_checkpoint(path)
    lin = m.policy.head.mlp[0]; bn = m.policy.head.mlp[1]
    feats = []
    h = lin.register_forward_hook(lambda mod, i, o: feats.append(o.detach()))
    m.eval()
    with torch.no_grad(): pe = m.predict_action(B)
    h.remove(); X = feats[0]
    r = {"ckpt": path, "running_var_median": float(bn.running_var.median()), "true_var_median": float(X.var(0).median()),
         "mean_offset_in_sd_median": float(((bn.running_mean - X.mean(0)).abs() / X.std(0)).median())}
    mb = copy.deepcopy(m).train()
    for mod in mb.modules():
        if isinstance(mod, torch.nn.BatchNorm1d): mod.momentum = 0.0
    with torch.no_grad():
        pb8 = torch.cat([mb.predict_action({k: v[i:i+8] for k, v in B.items()}) for i in range(0, len(y) - len(y) % 8, 8)])
        pball = mb.predict_action(B)
    mr = copy.deepcopy(m).train()
    recalibrate_batchnorm(mr, tr, 2000, 256, seed=0, device=torch.device("cpu"))
    mr.eval()
    with torch.no_grad(): pr = mr.predict_action(B)
    feats = []; h = mr.policy.head.mlp[0].register_forward_hook(lambda mod, i, o: feats.append(o.detach()))
    with torch.no_grad(): mr.predict_action(B)
    h.remove()
    r["mean_offset_in_sd_median_recal"] = float(((mr.policy.head.mlp[1].running_mean - feats[0].mean(0)).abs() / feats[0].std(0)).median())
    n8 = len(pb8)
    r["rows"] = [rep("eval-mode", pe), rep("batch-stat, whole held-out set", pball), rep("recalibrated eval-mode", pr)]
    r["eval_vs_batch_mean_abs"] = float((pe - pball).abs().mean()); r["recal_vs_batch_mean_abs"] = float((pr - pball).abs().mean())
    out.append(r); print(json.dumps(r), flush=True)
