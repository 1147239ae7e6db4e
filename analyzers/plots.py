"""The comparison figures: reward bars with CIs, stacked running times per step, agreement matrix.

Figures are built as ``matplotlib.figure.Figure`` objects with the Agg canvas, never through
pyplot's global figure registry, so batch jobs and tests do not leak state or need a display.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from analyzers.rewards import method_order

STAGE_COLOURS = {"render": "#bbbbbb", "perceive": "#4c72b0", "belief": "#55a868",
                 "decide": "#c44e52", "execute": "#8172b2", "record": "#937860"}
METHOD_COLOURS = {"best-segmentation": "#8c8c8c", "max-utility": "#4c72b0",
                  "pomdp": "#dd8452", "pomdp-hallucination": "#c44e52"}


def new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def plot_rewards(summary: pd.DataFrame, ax: Axes) -> Axes:
    """Mean reward per method with 95% CI error bars, one group of bars per task."""
    tasks = sorted(summary["task"].unique())
    methods = method_order(summary["method"].unique())
    width = 0.8 / max(len(methods), 1)
    for j, method in enumerate(methods):
        rows = summary[summary["method"] == method].set_index("task").reindex(tasks)
        x = np.arange(len(tasks)) + (j - (len(methods) - 1) / 2) * width
        mean = rows["reward_mean"].to_numpy(dtype=float)
        low = np.nan_to_num(mean - rows["reward_ci_low"].to_numpy(dtype=float))
        high = np.nan_to_num(rows["reward_ci_high"].to_numpy(dtype=float) - mean)
        ax.bar(x, mean, width, yerr=np.vstack([low, high]), capsize=3, label=method,
               color=METHOD_COLOURS.get(method))
    ax.set_xticks(np.arange(len(tasks)), tasks)
    ax.set_ylabel("mean reward per episode (95% CI)")
    ax.axhline(0.0, color="black", linewidth=0.6)
    ax.legend(fontsize="small")
    return ax


def plot_running_times(mean_timings: pd.DataFrame, ax: Axes) -> Axes:
    """Stacked seconds per stage; per time step one bar per method, methods left to right."""
    if mean_timings.empty:
        ax.text(0.5, 0.5, "no step timings", ha="center", va="center", transform=ax.transAxes)
        return ax
    methods = method_order(mean_timings.index.get_level_values("method").unique())
    steps = sorted(mean_timings.index.get_level_values("step").unique())
    width = 0.8 / max(len(methods), 1)
    for j, method in enumerate(methods):
        rows = mean_timings.xs(method, level="method").reindex(steps, fill_value=0.0)
        x = np.arange(len(steps)) + (j - (len(methods) - 1) / 2) * width
        bottom = np.zeros(len(steps))
        for stage in mean_timings.columns:
            seconds = rows[stage].to_numpy(dtype=float)
            ax.bar(x, seconds, width, bottom=bottom, color=STAGE_COLOURS.get(stage),
                   edgecolor="white", linewidth=0.4, label=stage if j == 0 else None)
            bottom += seconds
    ax.set_xticks(np.arange(len(steps)), [str(s) for s in steps])
    ax.set_xlabel("time step (bars: " + ", ".join(methods) + ")")
    ax.set_ylabel("seconds")
    ax.legend(fontsize="small", title="stage")
    return ax


def plot_agreement(matrix: pd.DataFrame, ax: Axes) -> Axes:
    """Decision-agreement matrix as a heat map with the shares written in."""
    values = matrix.to_numpy(dtype=float)
    ax.imshow(values, vmin=0.0, vmax=1.0, cmap="viridis")
    ax.set_xticks(range(len(matrix.columns)), matrix.columns, rotation=30, ha="right")
    ax.set_yticks(range(len(matrix.index)), matrix.index)
    for (i, j), v in np.ndenumerate(values):
        ax.text(j, i, "-" if np.isnan(v) else f"{v:.2f}", ha="center", va="center",
                color="white" if (np.isnan(v) or v < 0.6) else "black")
    ax.set_title("same action as")
    return ax


def comparison_figure(summary: pd.DataFrame, mean_timings: pd.DataFrame | None = None,
                      agreement: pd.DataFrame | None = None) -> Figure:
    """The figure `compare --plot` writes: rewards, and running times / agreement when available."""
    panels = 1 + (mean_timings is not None) + (agreement is not None and not agreement.empty)
    fig = new_figure(5.0 * panels, 4.2)
    axes = fig.subplots(1, panels, squeeze=False)[0]
    plot_rewards(summary, axes[0])
    axes[0].set_title("reward")
    k = 1
    if mean_timings is not None:
        plot_running_times(mean_timings, axes[k])
        axes[k].set_title("running time per step")
        k += 1
    if agreement is not None and not agreement.empty:
        plot_agreement(agreement, axes[k])
    return fig


def save_figure(fig: Figure, path: Path) -> Path:
    """Write a figure; the format follows the suffix (png, pdf, svg)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path
