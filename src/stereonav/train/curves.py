"""The training curves as one PNG: loss per stage, IoU per level, action MSE, against the global epoch."""

from __future__ import annotations

from pathlib import Path

from stereonav.atomic import save_figure


def _series(history: list[dict], section: str, key: str) -> tuple[list[int], list[float]]:
    xs, ys = [], []
    for rec in history:
        value = rec.get(section, {}).get(key)
        if value is not None:
            xs.append(rec["global_epoch"])
            ys.append(float(value))
    return xs, ys


def plot_curves(history: list[dict], path: str | Path, title: str = "") -> Path:
    """Write ``path`` (PNG) from the per-epoch records of :func:`stereonav.train.trainer.fit`.

    Panels: the optimised loss (train and validation, one colour per stage, dashed lines at
    stage boundaries); every validation metric whose name contains ``iou`` (one line per level);
    every metric whose name contains ``mse`` (train and validation). Empty panels are dropped.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    path = Path(path)
    stages: list[str] = []
    for rec in history:
        if rec["stage"] not in stages:
            stages.append(rec["stage"])
    metric_keys = sorted({k for rec in history for sec in ("train", "val") for k in rec.get(sec, {})})
    iou_keys = [k for k in metric_keys if "iou" in k.lower()]
    mse_keys = [k for k in metric_keys if "mse" in k.lower()]
    panels = ["loss"] + (["iou"] if iou_keys else []) + (["mse"] if mse_keys else [])

    fig, axes = plt.subplots(1, len(panels), figsize=(5.0 * len(panels), 3.6), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    boundaries = [rec["global_epoch"] - 0.5 for prev, rec in zip(history, history[1:]) if prev["stage"] != rec["stage"]]
    for ax, panel in zip(axes[0], panels):
        if panel == "loss":
            for i, stage in enumerate(stages):
                recs = [r for r in history if r["stage"] == stage]
                c = colours[i % len(colours)]
                ax.plot([r["global_epoch"] for r in recs], [r["train_loss"] for r in recs], "-o", ms=2, c=c,
                        label=f"{stage} train")
                val = [(r["global_epoch"], r["val_loss"]) for r in recs if r.get("val_loss") is not None]
                if val:
                    ax.plot(*zip(*val), "--s", ms=2, c=c, label=f"{stage} val")
            ax.set_ylabel("loss (the stage's objective)")
        else:
            keys = iou_keys if panel == "iou" else mse_keys
            sections = ("val",) if panel == "iou" else ("train", "val")
            for sec in sections:
                for key in keys:
                    xs, ys = _series(history, sec, key)
                    if xs:
                        ax.plot(xs, ys, "-" if sec == "val" else ":", marker="o", ms=2, label=f"{sec} {key}")
            ax.set_ylabel("IoU (validation)" if panel == "iou" else "mean squared error")
        for b in boundaries:
            ax.axvline(b, color="grey", lw=0.8, ls=":")
        ax.set_xlabel("epoch (all stages)")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return path
