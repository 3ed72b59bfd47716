"""The numbers StereoNavNet publishes, as data, so that the report can print them beside ours.

Transcribed by hand from ``paper/stereonavnet.tex``:

* Table I, "Per scene numerical results" (``tab: per-scene``): SR, SPL and NE for every scene and
  for the seen / novel / all averages, for RN (ResNet), DA (Depth Anything), MS
  (MobileStereoNet-3D), SNN and GT (ground-truth grid, the upper bound);
* Table II, "Computation cost of each approach" (``tab: computation-cost``);
* Table III, "Impact of modular learning" (``tab: modular``);
* Table IV, "Navigation performance with various grid sizes" (``tab: vary_grid``).

The paper prints SR and SPL as fractions (0.35) although the column headers say "%"; we keep
fractions. NE is in metres. The paper's scenes are OmniGibson scenes, not ours, so only the
split averages are comparable to our numbers; the per-scene rows are kept for completeness.

Known quirks of the source (kept as published, not "fixed"): a few of the paper's bold /
underline marks disagree with its own numbers (e.g. Beechwood_0_int NE: SNN 3.74 is second best
but DA 6.07 is underlined; Benevolence_0_int NE: SNN 0.32 beats the underlined DA 0.38). The
marks are not transcribed; the report recomputes them for our numbers with one consistent rule.

Every number is keyed by *our* method names (:mod:`stereonav.methods`).
"""

from __future__ import annotations

# Column order of Table I (our keys).
PAPER_METHODS: tuple[str, ...] = ("resnet", "mono-depth", "stereo-depth", "snn", "gt-grid")

SEEN_SCENES: tuple[str, ...] = (
    "Beechwood_0_int",
    "Beechwood_1_int",
    "Benevolence_0_int",
    "Benevolence_1_int",
    "Benevolence_2_int",
)
NOVEL_SCENES: tuple[str, ...] = (
    "Ihlen_0_int",
    "Ihlen_1_int",
    "Merom_0_int",
    "Merom_1_int",
    "Pomaria_0_int",
    "Pomaria_1_int",
    "Rs_int",
    "grocery_store_cafe",
)

# Episodes per scene in the paper's evaluation (SR values are multiples of 0.1).

# Row layout of Table I: scene -> (SR, SPL, NE), each a tuple in PAPER_METHODS order.
_TABLE_I_ROWS: dict[str, tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]] = {
    #                     SR: RN    DA    MS    SNN   GT      SPL: RN   DA    MS    SNN   GT      NE: RN  DA    MS    SNN   GT
    "Beechwood_0_int": ((0.40, 0.00, 0.10, 0.30, 0.60), (0.38, 0.00, 0.09, 0.30, 0.60), (3.10, 6.07, 6.17, 3.74, 1.83)),
    "Beechwood_1_int": ((0.00, 0.20, 0.30, 0.00, 0.20), (0.00, 0.20, 0.29, 0.00, 0.20), (7.05, 5.08, 3.79, 5.68, 3.92)),
    "Benevolence_0_int": ((0.90, 0.70, 0.40, 0.80, 0.80), (0.75, 0.66, 0.33, 0.72, 0.80), (0.24, 0.38, 1.12, 0.32, 0.39)),
    "Benevolence_1_int": ((0.00, 0.30, 0.20, 0.30, 0.30), (0.00, 0.30, 0.20, 0.30, 0.30), (4.39, 2.90, 4.06, 3.16, 3.67)),
    "Benevolence_2_int": ((0.00, 0.20, 0.30, 0.40, 0.20), (0.00, 0.20, 0.30, 0.40, 0.20), (2.71, 3.13, 1.62, 1.71, 2.77)),
    "Ihlen_0_int": ((0.90, 0.50, 0.40, 0.60, 1.00), (0.76, 0.49, 0.36, 0.59, 1.00), (0.40, 2.20, 1.60, 1.52, 0.00)),
    "Ihlen_1_int": ((0.00, 0.00, 0.30, 0.20, 0.40), (0.00, 0.00, 0.29, 0.20, 0.40), (5.16, 4.63, 3.54, 3.74, 2.81)),
    "Merom_0_int": ((0.50, 0.70, 0.40, 0.40, 0.80), (0.41, 0.70, 0.33, 0.31, 0.80), (1.76, 1.49, 3.38, 2.31, 0.70)),
    "Merom_1_int": ((0.30, 0.30, 0.40, 0.40, 0.50), (0.25, 0.30, 0.36, 0.37, 0.49), (2.99, 4.62, 2.62, 3.74, 2.46)),
    "Pomaria_0_int": ((0.00, 0.20, 0.20, 0.30, 0.60), (0.00, 0.19, 0.20, 0.30, 0.60), (5.88, 5.37, 4.67, 4.29, 1.44)),
    "Pomaria_1_int": ((0.00, 0.10, 0.20, 0.40, 0.30), (0.00, 0.09, 0.20, 0.39, 0.30), (4.77, 4.51, 4.05, 4.45, 3.65)),
    "Rs_int": ((0.00, 0.10, 0.30, 0.30, 0.40), (0.00, 0.10, 0.30, 0.30, 0.40), (2.65, 2.53, 2.61, 2.70, 1.35)),
    "grocery_store_cafe": ((0.00, 0.20, 0.10, 0.20, 0.60), (0.00, 0.20, 0.07, 0.20, 0.60), (7.20, 5.99, 5.77, 4.85, 1.92)),
}

_TABLE_I_AVERAGES: dict[str, tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]] = {
    "seen": ((0.26, 0.28, 0.26, 0.36, 0.42), (0.23, 0.27, 0.24, 0.34, 0.42), (3.50, 3.51, 3.35, 2.92, 2.52)),
    "novel": ((0.21, 0.26, 0.29, 0.35, 0.57), (0.18, 0.26, 0.26, 0.33, 0.57), (3.85, 3.92, 3.53, 3.45, 1.79)),
    "all": ((0.23, 0.27, 0.28, 0.35, 0.52), (0.20, 0.26, 0.26, 0.34, 0.51), (3.72, 3.76, 3.46, 3.25, 2.07)),
}

METRICS: tuple[str, ...] = ("SR", "SPL", "NE")


def _by_metric_and_method(row) -> dict[str, dict[str, float]]:
    return {metric: dict(zip(PAPER_METHODS, values)) for metric, values in zip(METRICS, row)}


# PER_SCENE[scene] = {"split": "seen"|"novel", "SR": {method: value}, "SPL": {...}, "NE": {...}}
PER_SCENE: dict[str, dict] = {
    scene: {"split": "seen" if scene in SEEN_SCENES else "novel", **_by_metric_and_method(row)}
    for scene, row in _TABLE_I_ROWS.items()
}

# AVERAGES[split][metric][method], split in {"seen", "novel", "all"}.
AVERAGES: dict[str, dict[str, dict[str, float]]] = {
    split: _by_metric_and_method(row) for split, row in _TABLE_I_AVERAGES.items()
}

# Table II. "real_time": > 30 Hz on an NVIDIA RTX 4070 (the paper's definition). The paper does
# not say at which resolution the MACs were counted (its images are 672×376).
REAL_TIME_THRESHOLD_HZ = 30.0
REAL_TIME_DEVICE = "NVIDIA RTX 4070"
COMPUTATION_COST: dict[str, dict] = {
    "resnet": {"macs": 1.82e9, "params": 11.35e6, "real_time": True},
    "mono-depth": {"macs": 91.38e9, "params": 35.52e6, "real_time": False},
    "stereo-depth": {"macs": 300.34e9, "params": 13.11e6, "real_time": False},
    "snn": {"macs": 9.53e9, "params": 1.15e6, "real_time": True},
}

# Table III: SNN over all 13 scenes, with / without modular (staged) training.
MODULAR_ABLATION: dict[str, dict[str, float]] = {
    "with": {"SR": 0.35, "SPL": 0.34, "NE": 3.25},
    "without": {"SR": 0.22, "SPL": 0.22, "NE": 3.66},
}

# Table IV: policies on ground-truth grids of n³ voxels (all 13 scenes), with the cost of the
# whole SNN built on that grid size.
GRID_SIZE_ABLATION: dict[int, dict[str, float]] = {
    64: {"SR": 0.52, "SPL": 0.51, "NE": 2.07, "macs": 9.53e9, "params": 1.15e6},
    16: {"SR": 0.39, "SPL": 0.39, "NE": 2.72, "macs": 6.22e9, "params": 1.06e6},
    4: {"SR": 0.22, "SPL": 0.20, "NE": 3.85, "macs": 4.53e9, "params": 0.95e6},
}
