"""A lift SNN checkpoint with ray evidence read at set weights (docs/training.md, "Free space from
the lift's own matching"): the source checkpoint's weights, ``lift_ray_evidence`` on, and the 64³
logits moved by ``at_weight · P(surface at the voxel) − beyond_weight · P(surface beyond it)``;
the 32³ stem's ray convolution stays at zero. With ``beyond_weight`` 4 a voxel whose pixel's sweep
puts all its mass beyond it loses 4 of logit: the network carves its own voxels with its own
matching, as ``--guide-voxels sgbm-carve`` does with SGBM's. Nothing is trained.

With ``--census`` the same two weights are set on the census evidence instead (``lift_census_evidence``:
the census matching cost of the gray images, which nothing learns), and the learnt sweep's, if the
source reads it, keep theirs.

    python scripts/ray_evidence_checkpoint.py SOURCE.pt OUT.pt [--beyond-weight 4] [--at-weight 0] [--census]
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import torch

from stereonav.perception.stereovoxelnet.lift import CENSUS_GAIN
from stereonav.policy.checkpoint import load_checkpoint, save_checkpoint
from stereonav.policy.factory import build_model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("source", type=Path, help="a lift SNN checkpoint (model.pt of a run, or the shipped one)")
    ap.add_argument("out", type=Path)
    ap.add_argument("--beyond-weight", type=float, default=4.0,
                    help="logit taken from a voxel per unit of its pixel's sweep mass beyond it")
    ap.add_argument("--at-weight", type=float, default=0.0,
                    help="logit added per unit of its pixel's sweep mass at its disparity")
    ap.add_argument("--census", action="store_true",
                    help="set the weights of the census evidence (turned on) instead of the learnt sweep's")
    args = ap.parse_args()
    if args.out.exists():
        raise SystemExit(f"{args.out} exists; choose another path")
    source, config, source_extra = load_checkpoint(args.source, expected_method="snn")
    if config.voxel_decoder != "lift":
        raise SystemExit(f"{args.source} has the {config.voxel_decoder!r} voxel decoder; {'census' if args.census else 'ray'} evidence needs the lift")
    config = dataclasses.replace(config, **{"lift_census_evidence" if args.census else "lift_ray_evidence": True})
    model = build_model("snn", config, pretrained=False)
    # every source tensor loads (a shape mismatch raises); only the evidence path's own are new
    unexpected = model.load_state_dict(source.state_dict(), strict=False).unexpected_keys
    if unexpected:
        raise SystemExit(f"{args.source}: tensors this lift does not have ({', '.join(unexpected[:3])}, ...)")
    lift = model.perception.lift
    weights = torch.tensor([args.at_weight, -args.beyond_weight])
    with torch.no_grad():
        if args.census:  # its outputs are scaled by CENSUS_GAIN
            lift.census64.weight.view(-1)[:] = weights / CENSUS_GAIN
        else:
            lift.ray64.weight.view(-1)[:] = weights
    evidence = "census_evidence" if args.census else "ray_evidence"
    extra = {**source_extra,
             f"{evidence}_set": {"source": str(args.source), "at_weight": args.at_weight,
                                 "beyond_weight": args.beyond_weight}}
    save_checkpoint(args.out, model, config, "snn", extra=extra)
    print(f"wrote {args.out}: {args.source} with {evidence.replace('_', ' ')}, 64³ logits + {args.at_weight:g}·P(at) "
          f"− {args.beyond_weight:g}·P(beyond)")


if __name__ == "__main__":
    main()
