"""Score a perception's voxels against a dataset's ground truth (``stereonav perception``).

For every ``frame_stride``-th frame of the chosen split it sums, over frames:

* per grid level s (the network's heads, 8³ … 64³): the soft IoU ``Σ p·g / Σ (p + g − p·g)`` (the
  training loss's, :func:`stereonav.perception.losses.soft_iou`) and the IoU of the prediction
  thresholded at ``threshold`` against the ground truth max-pooled to s³;
* at 64³, the precision / recall of occupied voxels within ``max_range`` metres below the robot's
  top, of obstacle columns there, and the false-obstacle / missed rates of the columns on the
  robot's next ``path_length`` metres of travel (:mod:`stereonav.perception.metrics`).

Sources: an ``snn`` checkpoint (its heads), ``sgbm`` (OpenCV SGBM's grid, no weights) or ``depth``
(a ``mono-depth`` or ``stereo-depth`` checkpoint's predicted depth, binned as the ground truth is:
the voxels its guide maps, :func:`stereonav.perception.voxelize.depth_to_voxels`); a source with one
64³ grid is max-pooled to the coarser levels. The result is ``perception.json`` and a top-view
figure ``topview.png`` (predicted vs ground-truth obstacle columns for a few frames).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from stereonav import constants as K
from stereonav.atomic import save_figure, write_json
from stereonav.geometry.grid import GridSpec, pool_grid
from stereonav.perception import metrics as M

SOURCES = ("snn", "sgbm", "depth")


def _load_predictor(source: str, checkpoint, camera, grid: GridSpec):
    """→ (predict(left (B,H,W,3) u8, right) → {size: (B, s, s, s) float}, description)."""
    import torch

    if source == "sgbm":
        from stereonav.perception.sgbm import sgbm_voxels

        def predict_sgbm(left: np.ndarray, right: np.ndarray) -> dict[int, np.ndarray]:
            return {grid.n: np.stack([sgbm_voxels(a, b, camera, grid) for a, b in zip(left, right)]).astype(np.float32)}

        return predict_sgbm, "OpenCV SGBM"
    if checkpoint is None:
        raise ValueError(f"--checkpoint is needed for an {source} source")
    model, config = _load_model(checkpoint, "snn" if source == "snn" else None, camera, grid)
    method = type(config).method
    if source == "depth":
        from stereonav.methods import method_names

        depth_methods = method_names(lambda m: m.guide == "depth")  # those whose guide maps predicted depth
        if method not in depth_methods:
            from stereonav.errors import CheckpointError

            raise CheckpointError(f"{checkpoint} is a {method!r} checkpoint; the depth source reads "
                                  f"{' or '.join(depth_methods)}")

    def predict_snn(left: np.ndarray, right: np.ndarray) -> dict[int, np.ndarray]:
        batch = {K.LEFT: torch.from_numpy(left), K.RIGHT: torch.from_numpy(right)}
        with torch.inference_mode():
            preds = model.predict_voxels(batch)
        return {s: p.float().numpy() for s, p in preds.items()}

    def predict_depth_voxels(left: np.ndarray, right: np.ndarray) -> dict[int, np.ndarray]:
        from stereonav.perception.voxelize import depth_to_voxels

        batch = {K.LEFT: torch.from_numpy(left), K.RIGHT: torch.from_numpy(right)}
        with torch.inference_mode():
            depth = model.predict_depth(batch)  # (B, H, W)
            return {grid.n: depth_to_voxels(depth, camera, grid, config.max_depth).numpy()}

    if source == "depth":
        return predict_depth_voxels, f"{checkpoint} ({method}: predicted depth → voxels)"
    return predict_snn, str(checkpoint)


def _load_model(checkpoint, method: str | None, camera, grid: GridSpec):
    """``(model in eval mode, config)`` of a checkpoint (of ``method``, if given) built for this
    dataset's camera and grid."""
    from stereonav.policy.checkpoint import load_checkpoint

    model, config, _ = load_checkpoint(checkpoint, expected_method=method, expected_grid=grid)
    if (config.camera.width, config.camera.height) != (camera.width, camera.height):
        raise ValueError(f"{checkpoint} was built for {config.camera.width}x{config.camera.height} images, "
                         f"the dataset holds {camera.width}x{camera.height}")
    return model.eval(), config


def frame_script_parser(doc: str):
    """The arguments every per-frame diagnosis script takes (``scripts/``): DATA, CHECKPOINT, and which
    frames, ``--split`` and ``--frame-stride`` (:func:`frame_jobs`); the description is ``doc``'s first paragraph."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("data")
    ap.add_argument("checkpoint")
    ap.add_argument("--split", default="all", choices=("all", K.TRAIN, K.VAL))
    ap.add_argument("--frame-stride", type=int, default=10)
    return ap


def frame_jobs(reader, split: str, frame_stride: int) -> list:
    """Every ``frame_stride``-th frame of the split's episodes: ``[(episode, t), ...]``."""
    if frame_stride < 1:
        raise ValueError(f"frame_stride must be ≥ 1, got {frame_stride}")
    episodes = reader.episodes(split)
    if not episodes:
        raise ValueError(f"{reader.root} has no {split!r} episodes")
    return [(e, t) for e in episodes for t in range(0, e.num_frames, frame_stride)]


def frame_batches(reader, jobs: list, batch_size: int):
    """Yield ``(chunk, left (B, H, W, 3) u8, right, gt (B, n, n, n) bool)`` over ``jobs`` in batches."""
    for start in range(0, len(jobs), batch_size):
        chunk = jobs[start:start + batch_size]
        frames = [reader.frame(e, t, keys=(K.LEFT, K.RIGHT, K.VOXELS)) for e, t in chunk]
        yield (chunk, np.stack([f[K.LEFT] for f in frames]), np.stack([f[K.RIGHT] for f in frames]),
               np.stack([f[K.VOXELS] for f in frames]).astype(bool))


def evaluate_perception(data, source: str = "snn", checkpoint=None, split: str = K.VAL, frame_stride: int = 10,
                        max_range: float = 2.0, path_length: float = 1.0, threshold: float = 0.5,
                        batch_size: int = 8, figure_frames: int = 4, progress: bool = True,
                        sweep: tuple[float, ...] = ()) -> tuple[dict, list]:
    """Run the source over the split's frames; → (results dict, [(left, pred64, gt64, corridor) for the figure]).

    ``sweep``: further thresholds at which the obstacle columns are scored too (``results["sweep"]``),
    to choose the threshold a planner maps with.
    """
    from tqdm import tqdm

    from stereonav.datasets.reader import DatasetReader
    from stereonav.geometry.robot import RobotSpec, robot_top

    if source not in SOURCES:
        raise ValueError(f"unknown perception source {source!r}; choose one of {', '.join(SOURCES)}")
    reader = DatasetReader(Path(data))
    if reader.modality != "stereo":
        raise ValueError(f"{data} is a {reader.modality!r} dataset: scoring a perception needs stereo images")
    camera, grid, robot = reader.camera, reader.grid, RobotSpec()
    predict, description = _load_predictor(source, checkpoint, camera, grid)
    top = robot_top(camera, robot)
    near = M.near_mask(grid, max_range, top)  # (n, n, n)
    near_cols = M.column_ranges(grid) <= max_range  # (n, n)
    jobs = frame_jobs(reader, split, frame_stride)
    soft: dict[int, list[float]] = {}  # size -> [Σ p·g, Σ (p + g − p·g)]
    hard: dict[int, M.Confusion] = {}
    near_vox, near_col, path_col = M.Confusion(), M.Confusion(), M.Confusion()
    swept = {float(th): (M.Confusion(), M.Confusion()) for th in sweep}  # threshold -> (near, path) columns
    figure: list = []
    pick = set(np.linspace(0, len(jobs) - 1, figure_frames).round().astype(int).tolist()) if figure_frames else set()
    bar = tqdm(total=len(jobs), desc=f"perception {source}", disable=not progress, unit="frame")
    start = 0
    for chunk, left, right, gt in frame_batches(reader, jobs, batch_size):  # gt: (B, 64, 64, 64) bool
        preds = predict(left, right)
        finest = preds[max(preds)]
        if finest.shape[-1] != grid.n:
            raise ValueError(f"the source's finest grid is {finest.shape[-1]}³; the metrics need {grid.n}³")
        levels = sorted(preds) if len(preds) > 1 else [s for s in (8, 16, 32, 64) if s <= grid.n]
        for size in levels:
            p = preds[size] if size in preds else pool_grid(finest, size)
            g = pool_grid(gt, size).astype(np.float32)
            acc = soft.setdefault(size, [0.0, 0.0])
            acc[0] += float((p * g).sum())
            acc[1] += float((p + g - p * g).sum())
            hard.setdefault(size, M.Confusion()).add(p >= threshold, g > 0)
        occ = finest >= threshold  # (B, 64, 64, 64)
        for i, (episode, t) in enumerate(chunk):
            near_vox.add(occ[i], gt[i], near)
            pred_cols, gt_cols = M.obstacle_columns(occ[i], grid, top), M.obstacle_columns(gt[i], grid, top)
            near_col.add(pred_cols, gt_cols, near_cols)
            poses = reader.open(episode).small(K.POSE)
            corridor = M.corridor_mask(M.path_ahead(poses, t, path_length), grid, robot.radius, camera.baseline / 2)
            path_col.add(pred_cols, gt_cols, corridor)
            for th, (near_c, path_c) in swept.items():
                cols_th = M.obstacle_columns(finest[i] >= th, grid, top)
                near_c.add(cols_th, gt_cols, near_cols)
                path_c.add(cols_th, gt_cols, corridor)
            if start + i in pick:
                figure.append({"left": left[i], "pred": pred_cols, "gt": gt_cols, "corridor": corridor,
                               "label": f"{episode.scene} #{episode.episode_id} t={t}"})
        bar.update(len(chunk))
        start += len(chunk)
    bar.close()
    reader.close()
    results = {
        "source": source,
        "model": description,
        "data": str(data),
        "split": split,
        "frames": len(jobs),
        "frame_stride": frame_stride,
        "threshold": threshold,
        "levels": {str(s): {"soft_iou": round(soft[s][0] / soft[s][1], 4) if soft[s][1] else None,
                            "iou": _round(hard[s].iou)} for s in sorted(soft)},
        "near": {"max_range_m": max_range, "robot_top_m": round(top, 3),
                 "voxels": near_vox.to_dict(), "columns": near_col.to_dict()},
        "path": {"length_m": path_length, "radius_m": robot.radius, "columns": path_col.to_dict()},
    }
    if swept:
        results["sweep"] = {str(th): {"near_columns": a.to_dict(), "path_columns": b.to_dict()}
                            for th, (a, b) in sorted(swept.items())}
    return results, figure


def _round(x: float):
    return None if math.isnan(x) else round(x, 4)


def plot_topview(figure: list, path: Path, title: str) -> Path:
    """One row per frame: the left image, predicted and ground-truth obstacle columns seen from above."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = len(figure)
    fig, axes = plt.subplots(rows, 3, figsize=(10, 2.9 * rows), squeeze=False)
    for row, item in zip(axes, figure):
        row[0].imshow(item["left"])
        row[0].set_title(item["label"], fontsize=8)
        for ax, key, name in ((row[1], "pred", "predicted"), (row[2], "gt", "ground truth")):
            # columns [x, z]: x left, z forward → show forward up, left on the left
            img = np.flipud(np.fliplr(item[key].T.astype(float)))
            ax.imshow(img, cmap="Greys", vmin=0, vmax=1, extent=(3.2, -3.2, 0, 6.4))
            ax.contour(np.flipud(np.fliplr(item["corridor"].T.astype(float))), levels=[0.5], colors="tab:orange",
                       extent=(3.2, -3.2, 6.4, 0), linewidths=1)
            ax.set_title(f"{name} obstacles (from above)", fontsize=8)
            ax.set_xlabel("left (m)", fontsize=7)
            ax.set_ylabel("forward (m)", fontsize=7)
            ax.tick_params(labelsize=6)
        for ax in row:
            if ax is row[0]:
                ax.axis("off")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=90)
    plt.close(fig)
    return path


def write_results(results: dict, out: Path) -> Path:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return write_json(out / "perception.json", results)


def middlebury_check(figure_path: str | None = None, grid_n: int = 64) -> dict:
    """SGBM on the real Middlebury Motorcycle pair: disparity errors, voxel IoU, and (optionally) a figure."""
    from stereonav.geometry.grid import GridSpec, pool_grid
    from stereonav.perception.sgbm import (
        SGBMParams,
        disparity_errors,
        middlebury_motorcycle,
        middlebury_voxels,
        sgbm_disparity,
    )

    pair = middlebury_motorcycle()
    params = SGBMParams(num_disparities=64, block_size=5)
    t = time.perf_counter()
    disp = sgbm_disparity(pair.left, pair.right, params)
    sgbm_ms = (time.perf_counter() - t) * 1e3
    err = disparity_errors(disp, pair.disparity)
    grid = GridSpec(n=grid_n)
    pred, gt = middlebury_voxels(pair, disp, grid), middlebury_voxels(pair, pair.disparity, grid)
    out = {**err, "sgbm_ms": sgbm_ms, "voxel_iou_64": float((pred & gt).sum() / max(1, (pred | gt).sum()))}
    p16, g16 = pool_grid(pred, 16), pool_grid(gt, 16)
    out["voxel_iou_16"] = float((p16 & g16).sum() / max(1, (p16 | g16).sum()))
    if figure_path:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=(13, 7.5))
        vmax = float(np.nanmax(pair.disparity))
        for i, (img, title) in enumerate(
            [(pair.left, "left image (Middlebury 2014 Motorcycle, ¼ scale)"),
             (pair.disparity, "ground-truth disparity"),
             (disp, f"SGBM disparity (EPE {err['epe']:.2f} px, bad-2 {100 * err['bad']:.1f} %)")]
        ):
            ax = fig.add_subplot(2, 3, i + 1)
            ax.imshow(img, cmap=None if img.ndim == 3 else "magma", vmin=0, vmax=vmax if img.ndim == 2 else None)
            ax.set_title(title, fontsize=9)
            ax.axis("off")
        for i, (vox, title) in enumerate([(gt, "voxels from ground-truth disparity"),
                                          (pred, f"voxels from SGBM (IoU {out['voxel_iou_64']:.2f} at 64³)")]):
            ax = fig.add_subplot(2, 3, 4 + i, projection="3d")
            x, y, z = np.nonzero(vox)
            ax.scatter(z * grid.voxel_size, x * grid.voxel_size + grid.x_min, y * grid.voxel_size, c=z, cmap="viridis", s=2)
            ax.set_xlabel("z forward (m)")
            ax.set_ylabel("x left (m)")
            ax.set_zlabel("y up (m)")
            ax.set_xlim(0, grid.extent)
            ax.set_ylim(grid.x_min, -grid.x_min)
            ax.set_zlim(0, 3)
            ax.view_init(elev=20, azim=-150)
            ax.set_title(title, fontsize=9)
        ax = fig.add_subplot(2, 3, 6)
        bad = np.abs(disp - pair.disparity)
        ax.imshow(np.where(np.isfinite(bad), bad, np.nan), cmap="inferno", vmin=0, vmax=4)
        ax.set_title("|SGBM − GT| (px, 0–4; blank = no match / no GT)", fontsize=9)
        ax.axis("off")
        fig.tight_layout()
        fig.savefig(figure_path, dpi=90)
        plt.close(fig)
    return out
