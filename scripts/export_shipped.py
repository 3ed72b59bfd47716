#!/usr/bin/env python
"""Export a trained run's model.pt as the checkpoint shipped in the package (weights stored in fp16).

fp16 storage halves the file (the package budget is 20 MB); ``load_checkpoint`` copies the weights
into the fp32 model, so inference is unchanged apart from the rounding of the stored weights.
A tensor that fp16 cannot hold (a BatchNorm running variance above 65,504 becomes inf, which
silently broke the SNN's decoder once) stays fp32. Before writing, both models predict actions on
one random batch at the model's resolution; the export is refused if they differ by more than
``--tolerance``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from stereonav.atomic import torch_save
from stereonav.policy.checkpoint import read_checkpoint

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "src/stereonav/assets/checkpoints/snn_cpu.pt"


def _action_difference(original: Path, exported: dict) -> float:
    """Max |Δ(v, ω)| between the run's model and the exported payload on one random batch."""
    from stereonav.evaluation.cost import random_inputs
    from stereonav.policy.checkpoint import load_checkpoint
    from stereonav.policy.factory import build_model, make_config

    ref, config, _ = load_checkpoint(original)
    new = build_model(exported["method"], make_config(exported["method"], exported["config"]), pretrained=False)
    new.load_state_dict(exported["state_dict"])  # fp16 tensors are copied into the fp32 model
    new.eval()
    batch = random_inputs(config.camera, b=4)
    with torch.no_grad():
        return float((ref.predict_action(batch) - new.predict_action(batch)).abs().max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("model", type=Path, help="a run's model.pt")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--tolerance", type=float, default=0.02, help="max |action difference| (m/s, rad/s) allowed")
    args = ap.parse_args()
    payload = read_checkpoint(args.model)
    kept_fp32 = []

    def shrink(name: str, v: torch.Tensor) -> torch.Tensor:
        if not v.is_floating_point():
            return v
        h = v.half()
        if not torch.isfinite(h).all():  # overflow (underflow of tiny weights to 0 is harmless)
            kept_fp32.append(name)
            return v
        return h

    payload["state_dict"] = {k: shrink(k, v) for k, v in payload["state_dict"].items()}
    diff = _action_difference(args.model, payload)
    print(f"kept in fp32: {kept_fp32 or 'none'}; max |action difference| on a random batch: {diff:.2e}")
    if not diff <= args.tolerance:
        raise SystemExit(f"refused: the fp16 export changes the actions by {diff:.3g} > {args.tolerance}")
    payload["extra"] = dict(payload.get("extra", {}), stored_dtype="float16", exported_from=str(args.model))
    torch_save(payload, args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
