"""PNG figures: box plots per metric in the manner of the paper's Fig. 5, learning curves (Fig. 4).

matplotlib runs with the non-interactive Agg backend; files are written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from marl_tsc.files import atomic_write

LABELS = {
    "avg_queue": "average queue length (vehicles per lane)",
    "avg_wait": "average wait time (s per vehicle)",
    "time_loss": "mean time loss (s per vehicle)",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def box_plots(
    rows: Sequence[dict], metric: str, controllers: Sequence[str], demands: Sequence[str], path: Path
) -> Path:
    """One panel per demand, one box per controller: median line, quartile box, 1.5 IQR whiskers."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(demands), figsize=(3.2 * len(demands) + 1, 3.6), squeeze=False)
    for ax, demand in zip(axes[0], demands, strict=True):
        data = [
            [float(r[metric]) for r in rows if r["controller"] == c and r["demand"] == demand]
            for c in controllers
        ]
        ax.boxplot(data, showfliers=True)
        ax.set_xticks(range(1, len(controllers) + 1), controllers, rotation=45, ha="right", fontsize=8)
        ax.set_title(demand)
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel(LABELS.get(metric, metric))
    fig.tight_layout()

    def save(tmp: Path) -> None:
        fig.savefig(tmp, format="png", dpi=120)

    atomic_write(path, save)
    plt.close(fig)
    return path


def learning_curves(curves: dict[str, Sequence[Sequence[dict]]], metrics: Sequence[str], path: Path) -> Path:
    """One panel per metric, one line per label: ``curves[label]`` holds one or more training
    runs (per-episode rows); several are drawn as their mean with the min-max band shaded."""
    import numpy as np

    plt = _pyplot()
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.4), squeeze=False)
    for ax, metric in zip(axes[0], metrics, strict=True):
        for label, runs in curves.items():
            length = min(len(rows) for rows in runs)
            episodes = [r["episode"] for r in runs[0][:length]]
            values = np.array([[float(r[metric]) for r in rows[:length]] for rows in runs])
            (line,) = ax.plot(episodes, values.mean(axis=0), label=label)
            if len(runs) > 1:
                ax.fill_between(
                    episodes, values.min(axis=0), values.max(axis=0), color=line.get_color(), alpha=0.2
                )
        ax.set_xlabel("training episode")
        ax.set_ylabel(LABELS.get(metric, metric))
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120))
    plt.close(fig)
    return path
