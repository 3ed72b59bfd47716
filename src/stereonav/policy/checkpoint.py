"""Checkpoints: a model's weights with its config, method and free-form extras, safe to load.

A checkpoint is untrusted input: it is read with ``torch.load(weights_only=True)`` and holds only
tensors and plain values (dicts, lists, str, numbers, bool, None). Written atomically
(:mod:`stereonav.atomic`) so a crash never leaves half a file.

Layout: ``{"format": "stereonav-checkpoint", "version": 1, "method": str, "config": dict,
"state_dict": {name: tensor}, "extra": dict}``.
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import torch
from torch import nn

from stereonav.atomic import torch_save
from stereonav.errors import CheckpointError
from stereonav.geometry.grid import GridSpec

FORMAT = "stereonav-checkpoint"
_ZIP_MAGIC = b"PK\x03\x04"  # every file torch.save writes (its zip format, the default since torch 1.6)
VERSION = 1


def _check_plain(value: Any, where: str) -> None:
    if value is None or isinstance(value, (bool, int, float, str, torch.Tensor)):
        return
    if isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_plain(v, f"{where}[{i}]")
        return
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(f"{where} has a non-string key {k!r}")
            _check_plain(v, f"{where}.{k}")
        return
    raise TypeError(f"{where} is a {type(value).__name__}; checkpoints store only plain values and tensors")


def save_checkpoint(path, model: nn.Module, config, method: str, extra: dict | None = None) -> Path:
    """Write ``model``'s weights with ``config`` (dataclass or dict) and ``extra``; returns the path."""
    path = Path(path)
    cfg = config.to_dict() if hasattr(config, "to_dict") else dict(config)
    extra = dict(extra or {})
    _check_plain(cfg, "config")
    _check_plain(extra, "extra")
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "method": str(method),
        "config": cfg,
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "extra": extra,
    }
    torch_save(payload, path)
    return path


def read_checkpoint(path) -> dict:
    """The validated payload (no model built)."""
    path = Path(path)
    if path.is_dir():
        inside = sorted(p.name for p in path.glob("*.pt"))
        hint = f" (it holds {', '.join(inside[:3])}: pass one of those)" if inside else ""
        raise CheckpointError(f"{path} is a directory, not a checkpoint file{hint}")
    if not path.is_file():
        raise CheckpointError(f"checkpoint not found: {path}")
    with open(path, "rb") as f:
        head = f.read(4)
    if not head:
        raise CheckpointError(f"{path} is not a readable checkpoint: the file is empty (0 bytes; an interrupted copy?)")
    # torch.save writes a zip archive; torch's own messages for other bytes are misleading (for
    # random bytes it suggests weights_only=False, which would run whatever the file holds)
    if head != _ZIP_MAGIC:
        raise CheckpointError(f"{path} is not a readable checkpoint: not a file written by torch.save "
                              f"(it starts with {head!r}, a checkpoint with {_ZIP_MAGIC!r})")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        raise CheckpointError(f"{path} is not a readable checkpoint: it holds objects other than tensors and plain "
                              "values, which are refused because loading them could run code") from exc
    except Exception as exc:
        reason = next((line for line in str(exc).splitlines() if line.strip()), type(exc).__name__)
        raise CheckpointError(f"{path} is not a readable checkpoint (damaged or truncated?): {reason}") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a stereonav checkpoint")
    if payload.get("version") != VERSION:
        raise CheckpointError(f"{path} has checkpoint version {payload.get('version')}, this build reads {VERSION}")
    for key in ("method", "config", "state_dict"):
        if key not in payload:
            raise CheckpointError(f"{path} lacks {key!r}")
    return payload


def load_checkpoint(path, expected_method: str | None = None, expected_grid: int | GridSpec | None = None):
    """Rebuild the model from a checkpoint → ``(model, config, extra)``; the model is in eval mode.

    ``expected_method``: refuse a checkpoint of another method. ``expected_grid``: an int is the
    policy grid size (64/16/4); a :class:`GridSpec` must equal the checkpoint's voxel grid.
    Any mismatch raises :class:`CheckpointError` naming both sides.
    """
    from stereonav.policy.factory import build_model, make_config

    payload = read_checkpoint(path)
    method, cfg_dict = payload["method"], payload["config"]
    if expected_method is not None and method != expected_method:
        raise CheckpointError(f"{path} is a {method!r} checkpoint, expected {expected_method!r}")
    if expected_grid is not None:
        if isinstance(expected_grid, GridSpec):
            saved = GridSpec.from_dict(cfg_dict.get("grid", {}))
            if saved != expected_grid:
                raise CheckpointError(f"{path} was trained on grid {saved}, expected {expected_grid}")
        elif int(cfg_dict.get("policy_grid", -1)) != int(expected_grid):
            raise CheckpointError(
                f"{path} has a {cfg_dict.get('policy_grid')}³ policy grid, expected {int(expected_grid)}³"
            )
    try:
        config = make_config(method, cfg_dict)
        model = build_model(method, config, pretrained=False)
    except (TypeError, ValueError, KeyError) as exc:
        raise CheckpointError(f"{path}: cannot rebuild the {method!r} model from its config: {exc}") from exc
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not fit the {method!r} model: {str(exc).splitlines()[0]}") from exc
    model.eval()
    return model, config, payload.get("extra", {})
