"""The three presets: ``smoke`` (tests, seconds), ``cpu`` (the default), ``paper`` (the paper's numbers).

A preset is a typed, frozen config; ``dataclasses.replace`` derives a variant and
:func:`to_dict` / :func:`from_dict` round-trip it through the ``config.json`` every run saves
beside its outputs. Only numbers that differ between presets live here; the fixed
conventions (camera, grid, robot) are in :mod:`stereonav.geometry`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from stereonav.geometry.camera import DEFAULT_RESOLUTION

PRESET_NAMES = ("smoke", "cpu", "paper")


@dataclass(frozen=True)
class DataConfig:
    """What to collect: the demonstration dataset of the seen scenes."""

    resolution: tuple[int, int] = DEFAULT_RESOLUTION
    """Image size ``(width, height)`` rendered and trained on (672×376 native, 336×188 on CPU)."""
    episodes_per_scene: int = 10
    """Expert demonstrations collected in each seen scene (the paper: 100)."""
    scenes: str = "seen"
    """Which scenes demonstrations come from (only ``seen`` ever, by the paper's protocol)."""
    max_steps: int = 500
    """Step limit of an episode (Habitat's 500)."""
    camera: dict = field(default_factory=dict)
    """Fields of the stereo camera besides its size (``hfov_deg``, ``baseline``, ``mount_height``;
    :class:`~stereonav.geometry.camera.CameraSpec`); empty = the ZED-like default."""

    def camera_spec(self):
        """The camera this preset renders, collects and trains with."""
        from stereonav.geometry.camera import CameraSpec

        return CameraSpec(*self.resolution, **self.camera)


@dataclass(frozen=True)
class ModelConfig:
    """Sizes that the model builders read (architecture details are fixed in the model code)."""

    alpha: float = 0.1
    """Weight of the policy loss in the joint stage, L = L_p + alpha · L_o (paper §IV-C)."""
    options: dict = field(default_factory=dict)
    """Further fields of the method's model config (``stereonav.policy``), e.g. a local path to
    pretrained weights ``{"resnet_weights": "/path/resnet18.pth"}``; none can be downloaded here."""
    method_options: dict = field(default_factory=dict)
    """Fields for one method only, ``{method: {field: value}}`` (``options``, e.g. from
    ``train --model-option``, win over them), e.g. the
    ``cpu`` preset's ``{"stereo-depth": {"stereo_scale": 0.5}}``."""

    def options_for(self, method: str) -> dict:
        """The model-config fields this preset sets for ``method``: its ``method_options``, then ``options``."""
        return {**self.method_options.get(method, {}), **self.options}


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation: stages, epochs, batches. The paper: Adam, lr 1e-3, 150 / 50 / 300 epochs, 80/20 split."""

    perception_epochs: int = 150
    """SNN stage 1: the perception module alone, soft-IoU loss on the ground-truth voxels."""
    policy_epochs: int = 50
    """SNN stage 2 (the policy alone, on ground-truth grids, MSE); also the policy stage of every baseline."""
    joint_epochs: int = 300
    """SNN stage 3: joint fine-tuning with L = L_p + alpha · L_o (the only stage with ``--no-modular``)."""
    depth_epochs: int = 150
    """Depth baselines, stage 1: the depth network on ground-truth depth / disparity."""
    stereo_depth_epochs: int | None = None
    """``stereo-depth``'s depth stage alone, if not ``depth_epochs`` (MobileStereoNet-3D trains ~1.4 s
    per sample on one core even at half resolution; the ``cpu`` preset gives it 2 epochs)."""
    batch_size: int = 16
    """Global batch size (split evenly across DistributedDataParallel processes). The paper does not
    give one; a batch of 8 SNN samples at 336×188 takes ~8 GB of RAM in training."""
    lr: float = 1e-3
    """Adam learning rate (paper §V)."""
    weight_decay: float = 0.0
    """Adam weight decay (the paper uses none)."""
    lr_schedule: str = "constant"
    """``constant`` (the paper) or ``cosine``: lr · ½(1 + cos(π e / E)) in epoch e of a stage of E epochs."""
    bn_recalibration_samples: int = 0
    """After every epoch, re-estimate each BatchNorm's running statistics as the plain average over
    this many training samples under the final weights (0 = keep PyTorch's running averages).
    Those averages follow the last ~10 batches (momentum 0.1) while the weights still move; with
    small batches the features' running means end up a fraction of a standard deviation off, which
    biases the deployed policy (docs/policy.md)."""
    grad_clip: float | None = None
    """Clip the gradient's global norm to this value; ``None`` = no clipping."""
    frame_stride: int = 1
    """Train on every k-th sample of the training split (consecutive frames of a demo are nearly
    identical, so a stride trades little information for a k-fold cheaper epoch on a CPU)."""
    val_frame_stride: int = 1
    """The same for the validation split."""
    photometric_augmentation: float = 0.0
    """Strength ``s`` of the random photometric change of each training stereo pair (brightness,
    contrast, colour, gamma; 0 = off, the paper's): stereonav.train.augment, docs/training.md."""
    seed: int = 0
    """Seeds model initialisation, shuffling and every RNG; a resumed run continues the same stream."""
    amp: bool = False
    """bf16 autocast of the forward pass (CPU: AMX-BF16 / AVX-512; CUDA: bf16); the loss, gradients
    and Adam stay fp32. On by default in the ``cpu`` preset, where it was measured faster with the
    same loss curve (docs/training.md); off elsewhere (not measured on a GPU here)."""
    num_threads: int | None = None
    """torch intra-op threads (``None`` = torch's default, one per core). On a machine shared with
    other jobs, 1 is often several times faster than 2: OpenMP threads that wait on a busy core
    spin and stall every convolution."""
    num_workers: int = 0
    """DataLoader worker processes (0 = load in the training process; 2 cores are busy computing)."""
    progress: bool = True
    """Show a tqdm progress bar per epoch (on rank 0 only)."""
    keep_stage_checkpoints: bool = True
    """Keep the weights at the end of each stage (``checkpoints/stage-<name>.pt``)."""
    frozen_cache_gib: float = 4.0
    """Memory (GiB) for keeping a frozen network's output per training frame: a depth baseline's
    depth images in its ``policy`` stage, computed once instead of every epoch (0 = recompute;
    off while ``photometric_augmentation`` changes the images). docs/training.md."""
    stage_overrides: dict = field(default_factory=dict)
    """Optimisation fields that differ in one stage, ``{stage: {field: value}}`` (only
    ``STAGE_FIELDS``; epochs are each stage's own fields). The ``ours`` recipe gives SNN's policy
    stage, which reads ground-truth grids alone, the optimisation of ``gt-grid`` (docs/policy.md)."""

    def __post_init__(self) -> None:
        from stereonav.methods.spec import STAGE_NAMES

        if self.frozen_cache_gib < 0:
            raise ValueError(f"frozen_cache_gib must be ≥ 0, got {self.frozen_cache_gib}")
        if not 0 <= self.photometric_augmentation < 1:
            raise ValueError(f"photometric_augmentation must be in [0, 1), got {self.photometric_augmentation}")
        for stage, fields in self.stage_overrides.items():
            if stage not in STAGE_NAMES:
                raise ValueError(f"stage_overrides: unknown stage {stage!r}; expected one of {', '.join(STAGE_NAMES)}")
            if not isinstance(fields, dict):
                raise ValueError(f"stage_overrides[{stage!r}] must be a mapping of fields, got {fields!r}")
            unknown = set(fields) - set(STAGE_FIELDS)
            if unknown:
                raise ValueError(f"stage_overrides[{stage!r}]: {', '.join(sorted(unknown))} cannot differ per stage; "
                                 f"choose from {', '.join(STAGE_FIELDS)}")

    def for_stage(self, stage: str) -> TrainConfig:
        """This config with ``stage``'s overrides applied (itself when it has none)."""
        fields = self.stage_overrides.get(stage)
        return dataclasses.replace(self, stage_overrides={}, **fields) if fields else self


STAGE_FIELDS = ("batch_size", "lr", "weight_decay", "lr_schedule", "frame_stride", "amp", "grad_clip",
                "bn_recalibration_samples", "photometric_augmentation")
"""The :class:`TrainConfig` fields a stage may set for itself (``TrainConfig.stage_overrides``)."""


@dataclass(frozen=True)
class EvalConfig:
    """Evaluation on the fixed episode files."""

    episodes_per_scene: int = 10
    """Fixed episodes per scene (the paper's table: 10)."""
    max_steps: int = 500
    """Step limit per episode."""


@dataclass(frozen=True)
class Preset:
    """One named, complete configuration of a reproduction."""

    name: str
    """``smoke``, ``cpu`` or ``paper`` (or a derived name)."""
    description: str
    """What this preset is for, in one line."""
    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    recipe: str = "paper"
    """The policy recipe applied on top (:mod:`stereonav.configs.recipes`); ``paper`` changes nothing."""

    def replace(self, **sections: Any) -> Preset:
        """A copy with some fields of some sections changed: ``p.replace(train={"amp": True})``."""
        changes = {}
        for section, values in sections.items():
            if not hasattr(self, section) or not dataclasses.is_dataclass(getattr(self, section)):
                changes[section] = values
                continue
            changes[section] = dataclasses.replace(getattr(self, section), **values)
        return dataclasses.replace(self, **changes)


def _smoke() -> Preset:
    return Preset(
        name="smoke",
        description="tests and CI: a handful of frames at 96×54, one epoch per stage; runs in seconds",
        data=DataConfig(resolution=(96, 54), episodes_per_scene=1, max_steps=150),  # the expert needs up to ~130 steps
        train=TrainConfig(
            perception_epochs=1, policy_epochs=1, joint_epochs=1, depth_epochs=1, batch_size=4, progress=False,
            frame_stride=4, num_threads=1,  # tiny tensors: one thread, and never stalls beside another job
        ),
        eval=EvalConfig(episodes_per_scene=1, max_steps=40),
    )


CPU_SNN_PERCEPTION = {"extractor_blocks": [1, 4, 1, 1], "input_scale": 2, "voxel_decoder": "lift",
                      "perception_loss": "iou+bce", "fc_hidden": 128, "latent_norm": True}
"""The ``cpu`` preset's SNN perception: 1 + 4 + 1 + 1 extractor blocks, the pair pooled ×2, the lift
voxel decoder (each voxel reads the stereo correlation where it projects), soft IoU + weighted BCE.
``fc_hidden`` and ``latent_norm`` only shape the authors' latent decoder: with
``voxel_decoder=latent`` this is the slim latent design measured before it (docs/training.md)."""


def _cpu() -> Preset:
    # Sized from measurements on the 2-core machine (docs/training.md): an image epoch is ~1000
    # samples (every 10th frame of ~10k, rotating).
    return Preset(
        name="cpu",
        description="the default: the whole reproduction on 2 CPU cores in a few hours, 336×188, "
        "fewer demonstrations and epochs than the paper",
        data=DataConfig(resolution=(336, 188), episodes_per_scene=40, max_steps=500),
        train=TrainConfig(
            # The SNN (below) trains ~3.8 samples/s here: 20 epochs of every 10th frame are two passes
            # over the data in ~90 min; the authors' design took 76 min for half a pass.
            perception_epochs=20,
            policy_epochs=20,
            joint_epochs=4,
            depth_epochs=5,
            stereo_depth_epochs=2,
            batch_size=8,
            frame_stride=10,
            val_frame_stride=20,
            amp=True,
            stage_overrides={"perception": {"lr_schedule": "cosine"}},
        ),
        # MobileStereoNet-3D as published costs ~6 s per 336×188 pair here (1 thread), i.e. ~6 h for
        # the evaluation alone; matching the pair at half resolution (~0.2 s) keeps the whole
        # reproduction inside 8 h. The paper preset runs it as published.
        # SNN: the slim extractor and the lift decoder, measured for the CPU budget (docs/training.md,
        # "Perception at a CPU budget"); the authors' design is the model config's default and the
        # paper preset's.
        model=ModelConfig(method_options={"stereo-depth": {"stereo_scale": 0.5}, "snn": dict(CPU_SNN_PERCEPTION)}),
        eval=EvalConfig(episodes_per_scene=10, max_steps=500),
    )


def _paper() -> Preset:
    return Preset(
        name="paper",
        description="the paper's numbers: 672×376, 100 demonstrations × 5 scenes, 150 / 50 / 300 epochs (a GPU)",
        data=DataConfig(resolution=(672, 376), episodes_per_scene=100, max_steps=500),
        train=TrainConfig(
            perception_epochs=150, policy_epochs=50, joint_epochs=300, depth_epochs=150, batch_size=16, num_workers=4
        ),
        eval=EvalConfig(episodes_per_scene=10, max_steps=500),
    )


_BUILDERS = {"smoke": _smoke, "cpu": _cpu, "paper": _paper}


def get_preset(name: str) -> Preset:
    """The named preset (``smoke``, ``cpu``, ``paper``); a fresh object every call."""
    try:
        return _BUILDERS[name]()
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; choose one of {', '.join(PRESET_NAMES)}") from None


def to_dict(preset: Preset) -> dict:
    """A JSON-ready dict of the whole preset (tuples become lists)."""
    return dataclasses.asdict(preset)


def from_dict(d: dict) -> Preset:
    """Inverse of :func:`to_dict`; unknown keys are an error (a typo must not pass silently)."""

    def build(cls, values: dict):
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise ValueError(f"unknown {cls.__name__} field(s): {', '.join(sorted(unknown))}")
        kwargs = dict(values)
        if cls is DataConfig and "resolution" in kwargs:
            kwargs["resolution"] = tuple(int(v) for v in kwargs["resolution"])
        return cls(**kwargs)

    d = dict(d)
    sections = {"data": DataConfig, "model": ModelConfig, "train": TrainConfig, "eval": EvalConfig}
    kwargs = {k: build(cls, d.pop(k)) for k, cls in sections.items() if k in d}
    unknown = set(d) - {"name", "description", "recipe"}
    if unknown:
        raise ValueError(f"unknown Preset field(s): {', '.join(sorted(unknown))}")
    return Preset(**d, **kwargs)


def apply_overrides(preset: Preset, overrides: Sequence[str]) -> Preset:
    """``preset`` with dotted ``SECTION.FIELD=VALUE`` overrides (``train.batch_size=64``,
    ``data.camera={"hfov_deg": 70}``); a value is JSON where it parses, else a string. An unknown
    section or field, or a value of the wrong kind, raises ``ValueError`` naming it."""
    import json

    sections = {f.name for f in dataclasses.fields(Preset) if dataclasses.is_dataclass(getattr(preset, f.name))}
    changes: dict[str, dict] = {}
    for text in overrides:
        key, sep, raw = text.partition("=")
        section, dot, name = key.strip().partition(".")
        if not sep or not dot or not name:
            raise ValueError(f"expected SECTION.FIELD=VALUE (e.g. train.batch_size=64), got {text!r}")
        if section not in sections:
            raise ValueError(f"{text!r}: unknown section {section!r}; choose one of {', '.join(sorted(sections))}")
        fields = {f.name: f for f in dataclasses.fields(getattr(preset, section))}
        if name not in fields:
            raise ValueError(f"{text!r}: {section} has no field {name!r}; its fields: {', '.join(fields)}")
        try:
            value = json.loads(raw)
        except ValueError:
            value = raw
        current = getattr(getattr(preset, section), name)
        if isinstance(current, tuple) and isinstance(value, list):
            value = tuple(value)
        if current is not None and not isinstance(value, type(current)) and not (
                isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool)):
            raise ValueError(f"{text!r}: {section}.{name} is a {type(current).__name__}, got {value!r}")
        if isinstance(current, float) and isinstance(value, int):
            value = float(value)
        changes.setdefault(section, {})[name] = value
    return preset.replace(**changes)
