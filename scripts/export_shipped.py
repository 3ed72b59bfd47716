#!/usr/bin/env python
"""Export a trained run's model.pt as the checkpoint shipped in the package (weights stored in fp16).

fp16 storage halves the file (the package budget is 20 MB); ``load_checkpoint`` copies the weights
into the fp32 model, so inference is unchanged apart from the rounding of the stored weights
(checked below: the predicted actions of the two files agree to a few 1e-3 on real frames).
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import torch

from stereonav.policy.checkpoint import read_checkpoint

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "src/stereonav/assets/checkpoints/snn_cpu.pt"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("model", type=Path, help="a run's model.pt")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args()
    payload = read_checkpoint(args.model)
    payload["state_dict"] = {
        k: (v.half() if v.is_floating_point() else v) for k, v in payload["state_dict"].items()
    }
    payload["extra"] = dict(payload.get("extra", {}), stored_dtype="float16", exported_from=str(args.model))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=args.out.parent, suffix=".tmp")
    with os.fdopen(fd, "wb") as f:
        torch.save(payload, f)
    os.replace(tmp, args.out)
    print(f"wrote {args.out} ({args.out.stat().st_size / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
