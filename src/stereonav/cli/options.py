"""Options shared by several subcommands: the preset, the camera, KEY=VALUE pairs."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from stereonav.configs.presets import Preset


def key_value(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` → ``(key, value)``, the value parsed as JSON where it parses (numbers,
    true/false, null, lists), else kept as a string (a path)."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        parsed = json.loads(value)
    except ValueError:
        parsed = value
    return key.strip(), parsed


def add_preset_option(p: argparse.ArgumentParser, what: str) -> None:
    from stereonav.configs.presets import PRESET_NAMES  # light: dataclasses only

    p.add_argument("--preset", default="cpu", choices=PRESET_NAMES,
                   help=f"the preset whose values are the defaults here: {what}")


def add_set_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="override any field of the preset (sections data, model, train, eval; e.g. "
                        "train.batch_size=64, data.camera='{\"hfov_deg\": 70}'); repeatable, applied last; "
                        "the run's saved config records the result")


def resolve_preset(name: str, overrides) -> Preset:
    """The named preset with ``--set`` overrides; a bad override is a clear error (exit code 2)."""
    from stereonav.configs.presets import apply_overrides, get_preset
    from stereonav.errors import ConfigError

    try:
        return apply_overrides(get_preset(name), overrides)
    except ValueError as exc:
        raise ConfigError(f"--set: {exc}") from None


def camera_fields() -> tuple[str, ...]:
    """The ``CameraSpec`` fields ``--camera`` may set (the size has ``--resolution``)."""
    import dataclasses

    from stereonav.geometry.camera import CameraSpec

    return tuple(f.name for f in dataclasses.fields(CameraSpec) if f.name not in ("width", "height"))


def _camera_field(text: str) -> tuple[str, float]:
    key, sep, value = text.partition("=")
    fields = camera_fields()
    if not sep or key.strip() not in fields:
        raise argparse.ArgumentTypeError(f"expected FIELD=VALUE with FIELD one of {', '.join(fields)}, got {text!r}")
    try:
        return key.strip(), float(json.loads(value))
    except (ValueError, TypeError):
        raise argparse.ArgumentTypeError(f"{key.strip()}: not a number: {value!r}") from None


def add_camera_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--camera", type=_camera_field, action="append", default=[], metavar="FIELD=VALUE",
                   help="a field of the stereo camera (hfov_deg, baseline, mount_height, znear, zfar; default: "
                        "the preset's, the ZED-like 90°, 0.12 m, 0.5 m); repeatable; the dataset records it")


def resolve_camera(preset, resolution, fields):
    """The preset's camera with the command line's size and fields; a bad value raises ValueError."""
    from stereonav.geometry.camera import CameraSpec

    size = tuple(int(x) for x in resolution) if resolution else tuple(preset.data.resolution)
    return CameraSpec(*size, **{**preset.data.camera, **dict(fields)})
