"""ONNX export of a trained agent's network, and an ONNX Runtime model with the torch model's interface.

An export is a directory::

    perceive.onnx   observation → h_o (B, 256) [and the (B, n, n, n) occupancy it came from]
    decide.onnx     h_o, goal [, waypoint] → (v, ω) (B, 2), decoded as the checkpoint's head decodes
    export.json     method, the model config, the graphs' inputs/outputs, versions, the parity check

Two graphs, not one, because a waypoint-guided agent maps the voxels between them
(:mod:`stereonav.expert.guidance`): :class:`OnnxModel` offers ``perceive`` / ``decide`` /
``predict_action`` / ``predict_voxels`` like :class:`~stereonav.policy.inference.InferenceModel`,
so :class:`~stereonav.policy.agent.LearnedAgent` runs either (``eval --runtime onnx``).

The graphs are traced (``torch.onnx.export(..., dynamo=True)``) from the same optimised fp32 copy
the torch runtime uses (:func:`~stereonav.policy.inference.optimize_for_inference`: BatchNorm
folded, the cost volume as grouped convolutions), at batch 1 and the checkpoint's image size.
``sgbm`` is not exportable (its grid is OpenCV's SGBM, not a network).

Needs the optional packages ``onnx``, ``onnxscript`` and ``onnxruntime`` (``pip install -e .[onnx]``).
The same export also runs under OpenVINO (``OnnxModel(path, engine="openvino")``, ``eval --runtime
openvino``; ``pip install -e .[openvino]``), which compiles the ONNX graphs for the CPU itself.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import nn

from stereonav.atomic import fsync_dir
from stereonav.constants import EXPORT_FORMATS, GOAL, VOXELS, WAYPOINT
from stereonav.errors import CheckpointError, StereoNavError
from stereonav.methods import get_method, method_names

if TYPE_CHECKING:
    from stereonav.policy.base import NavModel

EXPORT_FORMAT = "stereonav-onnx"
EXPORT_VERSION = 1
def exportable_methods() -> tuple[str, ...]:
    return method_names(lambda m: m.exportable)
FORMATS = EXPORT_FORMATS
ENGINES = ("onnxruntime", "openvino")
"""What runs an export's graphs: ONNX Runtime's CPU provider, or OpenVINO's CPU plugin."""


def _require_onnx():
    try:
        import onnx  # noqa: F401
        import onnxruntime  # noqa: F401
        import onnxscript  # noqa: F401
    except ImportError as exc:
        raise StereoNavError(f"ONNX export and the onnx runtime need the optional packages onnx, onnxscript and "
                             f"onnxruntime ({exc.name} is missing): pip install -e .[onnx]") from None


def observation_keys(method: str) -> tuple[str, ...]:
    """The batch keys ``perceive.onnx`` reads for ``method``."""
    return get_method(method).observes


class _Perceive(nn.Module):
    def __init__(self, model: NavModel, keys: tuple[str, ...], with_voxels: bool):
        super().__init__()
        self.model, self.keys, self.with_voxels = model, keys, with_voxels

    def forward(self, *inputs: torch.Tensor):
        h_o, voxels = self.model.perceive(dict(zip(self.keys, inputs)))
        return (h_o, voxels) if self.with_voxels else (h_o,)


class _Decide(nn.Module):
    def __init__(self, model: NavModel, guided: bool):
        super().__init__()
        self.model, self.guided = model, guided

    def forward(self, h_o: torch.Tensor, goal: torch.Tensor, *waypoint: torch.Tensor):
        batch = {GOAL: goal, **({WAYPOINT: waypoint[0]} if self.guided else {})}
        return self.model.decide(h_o, batch)


def example_inputs(config, method: str) -> dict[str, torch.Tensor]:
    """A batch of one observation of the right shapes and dtypes (zeros; images mid-grey)."""
    cam, n = config.camera, config.grid.n
    out: dict[str, torch.Tensor] = {}
    for key in observation_keys(method):
        if key == VOXELS:
            out[key] = torch.zeros(1, n, n, n, dtype=torch.uint8)
        else:
            out[key] = torch.full((1, cam.height, cam.width, 3), 128, dtype=torch.uint8)
    out[GOAL] = torch.tensor([[2.0, 1.0, 0.0]])
    if getattr(config, "guidance", "none") == "waypoint":
        out[WAYPOINT] = torch.tensor([[0.4, 1.0, 0.0]])
    return out


def export_onnx(model: NavModel, method: str, out: str | Path, parity_batches=None, quiet: bool = True) -> dict:
    """Export ``model`` (eval mode) into the directory ``out``; returns what ``export.json`` records.

    ``parity_batches``: observations (dicts of batch-1 tensors), or a function that makes them, on
    which the exported graphs must give the torch runtime's actions; the worst differences go into
    ``export.json``. A function is called after tracing: tracing after MuJoCo's EGL rendering in
    the same process crashes (torch 2.14; docs/models.md), so frames are rendered second. The
    directory is written whole or not at all (built beside it, then renamed).
    """
    _require_onnx()
    import onnxruntime  # noqa: F401

    if method not in exportable_methods():
        raise StereoNavError(f"{method!r} cannot be exported to ONNX"
                             + (" (its grid is OpenCV's SGBM, not a network)" if method == "sgbm" else "")
                             + f"; exportable: {', '.join(exportable_methods())}")
    from stereonav.policy.inference import optimize_for_inference

    out = Path(out)
    if out.exists():
        raise StereoNavError(f"{out} exists; choose a new --out (an export is never overwritten)")
    config = model.config
    fast = optimize_for_inference(model, bf16=False, channels_last=False).model  # fp32, BN folded
    guided = getattr(config, "guidance", "none") == "waypoint"
    keys = observation_keys(method)
    example = example_inputs(config, method)
    with torch.inference_mode():
        h_o, voxels = fast.perceive(example)
    with_voxels = voxels is not None
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        perceive_outputs = ["h_o"] + (["voxels"] if with_voxels else [])
        decide_inputs = ["h_o", GOAL] + ([WAYPOINT] if guided else [])
        _export(_Perceive(fast, keys, with_voxels), tuple(example[k] for k in keys), tmp / "perceive.onnx",
                list(keys), perceive_outputs, quiet)
        _export(_Decide(fast, guided), (h_o, example[GOAL], *((example[WAYPOINT],) if guided else ())),
                tmp / "decide.onnx", decide_inputs, ["action"], quiet)
        meta = {
            "format": EXPORT_FORMAT, "format_version": EXPORT_VERSION, "method": method,
            "config": config.to_dict(), "perceive": {"inputs": list(keys), "outputs": perceive_outputs},
            "decide": {"inputs": decide_inputs, "outputs": ["action"]},
            "torch": torch.__version__, "onnxruntime": __import__("onnxruntime").__version__,
        }
        (tmp / "export.json").write_text(json.dumps(meta, indent=1) + "\n")
        batches = parity_batches() if callable(parity_batches) else parity_batches
        if batches:
            meta["parity"] = parity(fast, OnnxModel(tmp), batches)
            (tmp / "export.json").write_text(json.dumps(meta, indent=1) + "\n")
        os.replace(tmp, out)
        fsync_dir(out.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return meta


def _export(module: nn.Module, args: tuple, path: Path, input_names, output_names, quiet: bool) -> None:
    import contextlib
    import io
    import warnings

    sink = io.StringIO()
    with torch.inference_mode(False), warnings.catch_warnings(), \
            contextlib.redirect_stdout(sink if quiet else None), contextlib.redirect_stderr(sink if quiet else None):
        warnings.simplefilter("ignore")
        torch.onnx.export(module.eval(), args, str(path), input_names=list(input_names),
                          output_names=list(output_names), dynamo=True, external_data=False)


def parity(torch_model: NavModel, onnx_model: OnnxModel, batches) -> dict:
    """Worst differences between the torch and ONNX runtimes over ``batches``: h_o, voxels, actions."""
    h_err, vox_err, act_err, same = 0.0, 0.0, 0.0, 0
    for batch in batches:
        with torch.inference_mode():
            h_t, v_t = torch_model.perceive(batch)
            a_t = torch_model.decide(h_t, batch)
        h_o, v_o = onnx_model.perceive(batch)
        a_o = onnx_model.decide(h_o, batch)
        h_err = max(h_err, float((h_t - h_o).abs().max()))
        if v_t is not None:
            assert v_o is not None  # exported with a voxels output because the model has one
            vox_err = max(vox_err, float((v_t - v_o).abs().max()))
        act_err = max(act_err, float((a_t - a_o).abs().max()))
        same += int(torch.allclose(a_t, a_o, atol=1e-4))
    return {"frames": len(batches), "max_abs_h_o": h_err, "max_abs_voxels": vox_err, "max_abs_action": act_err,
            "actions_equal": same}


class _OpenVinoSession:
    """One ONNX graph compiled by OpenVINO for the CPU, with ONNX Runtime's ``run(None, feeds)`` call."""

    def __init__(self, path: Path, threads: int | None):
        try:
            import openvino as ov
        except ImportError:
            raise StereoNavError("the openvino runtime needs the optional package openvino: "
                                 "pip install -e .[openvino]") from None
        config: dict[str, str | int] = {"PERFORMANCE_HINT": "LATENCY"}  # batch 1, one stream: the agent's case
        if threads is not None:
            config["INFERENCE_NUM_THREADS"] = int(threads)
        self._compiled = ov.Core().compile_model(str(path), "CPU", config)
        self._request = self._compiled.create_infer_request()

    def run(self, _output_names, feeds: dict) -> list[np.ndarray]:
        results = self._request.infer(feeds)
        return [np.asarray(results[port]) for port in self._compiled.outputs]


class OnnxModel:
    """An export directory run by ONNX Runtime (or OpenVINO), with the torch inference model's interface."""

    def __init__(self, path: str | Path, threads: int | None = None, spin: bool = False, engine: str = "onnxruntime"):
        if engine not in ENGINES:
            raise ValueError(f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")
        _require_onnx()
        import onnxruntime as ort

        from stereonav.policy.factory import make_config

        self.path = Path(path)
        meta_path = self.path / "export.json"
        if not meta_path.is_file():
            raise CheckpointError(f"{self.path} is not an ONNX export (no export.json); make one with "
                                  "`stereonav export --format onnx`")
        self.meta = json.loads(meta_path.read_text())
        if self.meta.get("format") != EXPORT_FORMAT:
            raise CheckpointError(f"{meta_path} is not a stereonav ONNX export")
        self.method = self.meta["method"]
        self.config = make_config(self.method, self.meta["config"])
        options = ort.SessionOptions()
        if threads is not None:
            options.intra_op_num_threads = int(threads)
        options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        # By default idle threads sleep rather than spin, as torch's do under the CLI
        # (OMP_WAIT_POLICY=PASSIVE): spinning ORT threads take the cores from everything else the
        # process runs between calls (rendering, the guide). ``spin=True`` is ORT's own default,
        # a little faster for a process that only runs the network.
        options.add_session_config_entry("session.intra_op.allow_spinning", "1" if spin else "0")
        self.engine = engine
        if engine == "openvino":
            self._perceive = _OpenVinoSession(self.path / "perceive.onnx", threads)
            self._decide = _OpenVinoSession(self.path / "decide.onnx", threads)
        else:
            self._perceive = ort.InferenceSession(str(self.path / "perceive.onnx"), options,
                                                  providers=["CPUExecutionProvider"])
            self._decide = ort.InferenceSession(str(self.path / "decide.onnx"), options,
                                                providers=["CPUExecutionProvider"])
        self.bf16 = False

    def eval(self) -> OnnxModel:
        return self

    @staticmethod
    def _np(value) -> np.ndarray:
        return value.detach().cpu().numpy() if isinstance(value, torch.Tensor) else np.asarray(value)

    def perceive(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor | None]:
        feeds = {}
        for key in self.meta["perceive"]["inputs"]:
            if key not in batch:
                raise KeyError(f"the exported {self.method} model needs {key!r} (batch keys: {sorted(batch)})")
            feeds[key] = self._np(batch[key])
        outs = self._perceive.run(None, feeds)
        h_o = torch.from_numpy(outs[0])
        voxels = torch.from_numpy(outs[1]) if len(outs) > 1 else None
        return h_o, voxels

    def decide(self, h_o: torch.Tensor, batch: dict) -> torch.Tensor:
        feeds = {"h_o": self._np(h_o).astype(np.float32)}
        for key in self.meta["decide"]["inputs"][1:]:
            if key not in batch:
                raise KeyError(f"the exported {self.method} model needs {key!r} (batch keys: {sorted(batch)})")
            feeds[key] = self._np(batch[key]).astype(np.float32)
        return torch.from_numpy(self._decide.run(None, feeds)[0])

    def predict_action(self, batch: dict) -> torch.Tensor:
        h_o, _ = self.perceive(batch)
        return self.decide(h_o, batch)

    def predict_voxels(self, batch: dict, only_finest: bool = True) -> dict[int, torch.Tensor]:
        _, voxels = self.perceive(batch)
        if voxels is None:
            raise ValueError(f"the exported {self.method} model predicts no voxels")
        return {int(voxels.shape[-1]): voxels}
