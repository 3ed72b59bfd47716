#!/usr/bin/env python3
"""BatchNorm diagnosis of trained grid policies (docs/policy.md).

    python scripts/bn_diagnosis.py --data DATASET CKPT [CKPT ...]

For each checkpoint, on every 3rd frame of the dataset's validation split: how far the first
BatchNorm's running mean is from the features' true mean (in standard deviations), and the
predictions in eval mode, with the batch statistics of the whole held-out set, and in eval mode
after recalibrating over 2,000 training frames (MSE, mean ω for goals > 10° left, how often the
sign of ω is right). One JSON line per checkpoint.
"""

from __future__ import annotations

import argparse
import copy
import json

import numpy as np
import torch

from stereonav.datasets.grid_dataset import GridDataset
from stereonav.policy.checkpoint import load_checkpoint
from stereonav.train.trainer import recalibrate_batchnorm


def stack(ds, indices) -> dict:
    items = [ds[i] for i in indices]
    return {k: torch.stack([it[k] for it in items]) for k in items[0]}


def first_features(model, batch) -> torch.Tensor:
    """The output of the policy head's first linear layer (what its BatchNorm normalises)."""
    feats: list[torch.Tensor] = []
    hook = model.policy.head.mlp[0].register_forward_hook(lambda mod, i, o: feats.append(o.detach()))
    with torch.no_grad():
        model.predict_action(batch)
    hook.remove()
    return feats[0]


def mean_offset_in_sd(bn, features: torch.Tensor) -> float:
    return float(((bn.running_mean - features.mean(0)).abs() / features.std(0)).median())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("checkpoints", nargs="+")
    args = ap.parse_args()
    torch.set_num_threads(1)

    val, train = GridDataset(args.data, "val"), GridDataset(args.data, "train")
    batch = stack(val, range(0, len(val), 3))
    y, sin_goal = batch["action"], batch["goal"][:, 2]
    left, right = sin_goal > np.sin(np.radians(10)), sin_goal < -np.sin(np.radians(10))

    def report(name: str, pred: torch.Tensor) -> dict:
        return {"name": name, "mse": float(((pred - y) ** 2).mean()), "w_left": float(pred[left, 1].mean()),
                "w_left_label": float(y[left, 1].mean()), "sign_left": float((pred[left, 1] > 0).float().mean()),
                "sign_right": float((pred[right, 1] < 0).float().mean())}

    for path in args.checkpoints:
        model, _, _ = load_checkpoint(path)
        model.eval()
        bn = model.policy.head.mlp[1]
        features = first_features(model, batch)
        with torch.no_grad():
            pred_eval = model.predict_action(batch)
        row = {"ckpt": path, "running_var_median": float(bn.running_var.median()),
               "true_var_median": float(features.var(0).median()),
               "mean_offset_in_sd_median": mean_offset_in_sd(bn, features)}

        batch_stat = copy.deepcopy(model).train()  # normalise with the batch's own statistics
        for mod in batch_stat.modules():
            if isinstance(mod, torch.nn.BatchNorm1d):
                mod.momentum = 0.0
        with torch.no_grad():
            pred_batch = batch_stat.predict_action(batch)

        recal = copy.deepcopy(model).train()
        recalibrate_batchnorm(recal, train, 2000, 256, seed=0, device=torch.device("cpu"))
        recal.eval()
        with torch.no_grad():
            pred_recal = recal.predict_action(batch)
        row["mean_offset_in_sd_median_recal"] = mean_offset_in_sd(recal.policy.head.mlp[1],
                                                                  first_features(recal, batch))
        row["rows"] = [report("eval-mode", pred_eval), report("batch-stat, whole held-out set", pred_batch),
                       report("recalibrated eval-mode", pred_recal)]
        row["eval_vs_batch_mean_abs"] = float((pred_eval - pred_batch).abs().mean())
        row["recal_vs_batch_mean_abs"] = float((pred_recal - pred_batch).abs().mean())
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
