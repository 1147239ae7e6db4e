"""The comparison figures: reward bars with CIs, stacked running times per step, agreement matrix.

Made to be read by someone who did not write them: every bar carries its number, legends sit
outside the data, each method has one colour everywhere (``objcomp_replay.colours``) and stages
have colours no method uses.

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

from analyzers.order import method_order
from objcomp_replay.colours import method_hex

# stages in greens (compute) and purples (simulator, recorder): never a method's colour, which are
# grey, blue, orange, red (objcomp_replay.colours) on every figure and viewer panel
STAGE_COLOURS = {"perceive": "#c7e9c0", "belief": "#74c476", "decide": "#238b45",
                 "render": "#dadaeb", "execute": "#9e9ac8", "record": "#6a51a3"}


def method_colour(method: str) -> str:
    return method_hex(method)


def new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def legend_below(ax: Axes, ncol: int = 2, **kwargs) -> None:
    """The legend under the axes' (sub)figure, outside the data and the axis labels
    (constrained layout makes room for it)."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.figure.legend(handles, labels, loc="outside lower center", ncol=ncol,
                         fontsize="small", frameon=False, **kwargs)


def reward_floor(episodes: pd.DataFrame) -> float | None:
    """0.0 when no episode's reward is negative (the tasks' rewards count objects), else None.

    A Student-t interval from two episodes can reach far below zero for a reward that cannot be
    negative (issue 26 saw an axis to -15); the reward figure clips intervals and axis there.
    """
    if "reward" not in episodes.columns or episodes.empty:
        return None
    rewards = pd.to_numeric(episodes["reward"], errors="coerce").dropna()
    return 0.0 if len(rewards) and bool((rewards >= 0).all()) else None


def plot_rewards(summary: pd.DataFrame, ax: Axes, *, floor: float | None = None,
                 title: str | None = "mean reward per episode") -> Axes:
    """Mean reward per method with 95% CI error bars, one group of bars per task.

    Every bar carries its mean and its number of episodes as text above its error bar (inside
    the bar the whisker crossed the number), and a marker at its top, so a zero mean is still
    seen. ``floor`` (e.g. ``reward_floor(episodes)``): the lowest reward possible; the intervals
    and the axis are clipped there, and the axis label says so.
    """
    tasks = sorted(summary["task"].unique())
    methods = method_order(summary["method"].unique())
    width = 0.8 / max(len(methods), 1)
    top = 0.0
    for j, method in enumerate(methods):
        rows = summary[summary["method"] == method].set_index("task").reindex(tasks)
        x = np.arange(len(tasks)) + (j - (len(methods) - 1) / 2) * width
        mean = rows["reward_mean"].to_numpy(dtype=float)
        ci_low = rows["reward_ci_low"].to_numpy(dtype=float)
        ci_high = rows["reward_ci_high"].to_numpy(dtype=float)
        if floor is not None:
            ci_low = np.maximum(ci_low, floor)
        low = np.nan_to_num(mean - ci_low)
        high = np.nan_to_num(ci_high - mean)
        n = (rows["episodes"].to_numpy() if "episodes" in rows.columns
             else np.full(len(tasks), np.nan))
        colour = method_colour(method)
        ax.bar(x, mean, width, yerr=np.vstack([low, high]), capsize=3, label=method,
               color=colour, edgecolor="black", linewidth=0.5, error_kw={"linewidth": 1})
        ax.plot(x, mean, "_", color="black", markersize=width * 40, markeredgewidth=1.5)
        for xi, m, hi, k in zip(x, mean, mean + high, n):
            if np.isfinite(m):
                above = max(float(m), float(hi) if np.isfinite(hi) else float(m), 0.0)
                top = max(top, above)
                count = f"\nn={int(k)}" if np.isfinite(k) else ""
                ax.annotate(f"{m:.2f}{count}", (xi, above), xytext=(0, 3),
                            textcoords="offset points", ha="center", va="bottom",
                            fontsize="x-small", gid="reward-label")
    ax.set_xticks(np.arange(len(tasks)), tasks)
    ax.set_ylabel("mean reward (95% CI" + (f", cut at {floor:g})" if floor is not None
                                           else ")"))
    ax.axhline(0.0, color="black", linewidth=0.6)
    if floor is not None:
        ax.set_ylim(bottom=floor)
    ax.set_ylim(top=max(ax.get_ylim()[1], top + 0.18 * max(top - (floor or 0.0), 1.0)))
    if title:
        ax.set_title(title)
    legend_below(ax)
    return ax


def plot_running_times(mean_timings: pd.DataFrame, ax: Axes,
                       method: str | None = None) -> Axes:
    """Stacked seconds per stage and time step, for one method (the first when not given).

    One method per axes: bars of several methods side by side at each step were unreadable
    (which bar is which method?); draw one axes per method (``plot_running_times_by_method``).
    """
    if mean_timings.empty:
        ax.text(0.5, 0.5, "no step timings", ha="center", va="center", transform=ax.transAxes)
        return ax
    methods = method_order(mean_timings.index.get_level_values("method").unique())
    method = method or methods[0]
    steps = sorted(mean_timings.index.get_level_values("step").unique())
    rows = mean_timings.xs(method, level="method").reindex(steps, fill_value=0.0)
    bottom = np.zeros(len(steps))
    for stage in mean_timings.columns:
        seconds = rows[stage].to_numpy(dtype=float)
        ax.bar(np.arange(len(steps)), seconds, 0.7, bottom=bottom,
               color=STAGE_COLOURS.get(stage, "#cccccc"), edgecolor="black", linewidth=0.4,
               label=stage)
        bottom += seconds
    ax.set_xticks(np.arange(len(steps)), [str(s) for s in steps])
    ax.margins(y=0.08)
    ax.set_title(method, fontsize="medium", color=method_colour(method))
    ax.set_ylabel("seconds")
    return ax


def plot_running_times_by_method(mean_timings: pd.DataFrame, fig) -> list[Axes]:
    """One stacked-bar axes per method in ``fig`` (a Figure or SubFigure), shared y, stage legend
    below the last; x is the time step."""
    methods = method_order(mean_timings.index.get_level_values("method").unique()) \
        if not mean_timings.empty else [None]
    axes = fig.subplots(len(methods), 1, sharex=True, sharey=True, squeeze=False)[:, 0]
    for ax, method in zip(axes, methods):
        plot_running_times(mean_timings, ax, method)
    axes[-1].set_xlabel("time step")
    legend_below(axes[-1], ncol=len(mean_timings.columns) or 1, title="stage")
    return list(axes)


def plot_agreement(matrix: pd.DataFrame, ax: Axes, *, of: str = "steps") -> Axes:
    """Decision-agreement matrix as a heat map with the shares written in.

    ``of``: what a share counts, in the title and the colour bar -- "steps" (counterfactual
    agreement over every recorded step) or e.g. "first decisions" (the model protocol's).
    """
    values = matrix.to_numpy(dtype=float)
    image = ax.imshow(values, vmin=0.0, vmax=1.0, cmap="viridis")
    ax.set_xticks(range(len(matrix.columns)), matrix.columns, rotation=30, ha="right")
    ax.set_yticks(range(len(matrix.index)), matrix.index)
    for (i, j), v in np.ndenumerate(values):
        ax.text(j, i, "-" if np.isnan(v) else f"{v:.2f}", ha="center", va="center",
                color="white" if (np.isnan(v) or v < 0.6) else "black")
    ax.set_title(f"same action as (share of {of})")
    ax.figure.colorbar(image, ax=ax, shrink=0.5, label=f"share of {of}")
    return ax


def comparison_figure(summary: pd.DataFrame, mean_timings: pd.DataFrame | None = None,
                      agreement: pd.DataFrame | None = None, *,
                      reward_floor: float | None = None) -> Figure:
    """The figure `compare --plot` writes: rewards, and running times / agreement when available.

    Panels are sub-figures side by side; running times are one small panel per method.
    """
    has_agreement = agreement is not None and not agreement.empty
    widths = [4.6] + ([4.2] if mean_timings is not None else []) + ([5.0] if has_agreement else [])
    n_methods = (len(mean_timings.index.get_level_values("method").unique())
                 if mean_timings is not None and not mean_timings.empty else 1)
    fig = new_figure(sum(widths), max(4.6, 1.6 * n_methods + 1.2))
    subs = fig.subfigures(1, len(widths), width_ratios=widths, squeeze=False)[0]
    ax = subs[0].subplots()
    plot_rewards(summary, ax, floor=reward_floor, title="reward")
    k = 1
    if mean_timings is not None:
        subs[k].suptitle("running time per step", fontsize="large")
        plot_running_times_by_method(mean_timings, subs[k])
        k += 1
    if has_agreement:
        plot_agreement(agreement, subs[k].subplots())
    return fig


def save_figure(fig: Figure, path: Path) -> Path:
    """Write a figure; the format follows the suffix (png, pdf, svg)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    return path
