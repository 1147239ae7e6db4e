"""The per-step figure of the comparison notebook: what was seen, believed and chosen.

Kept here (not in the notebook) so the figure is tested like every other one.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from analyzers.plots import legend_below, method_colour, new_figure
from objcomp_replay.colours import palette, stable_object_ids
from objcomp_replay.types import StepRecord

# one colour per patch index, as in the Rerun recordings; an object takes the colour of its lowest
# patch (objcomp_replay.colours.stable_object_ids), so the same object has the same colour in
# every composition panel
PALETTE = palette(512)


def colour_labels(labels: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    """Blend a label image (-1 = none) over the RGB frame."""
    out = rgb.copy()
    inside = labels >= 0
    out[inside] = (0.35 * rgb[inside] + 0.65 * PALETTE[labels[inside] % len(PALETTE)]).astype(np.uint8)
    return out


def crop_box(labels: np.ndarray, margin: int = 12) -> tuple[slice, slice]:
    """The patches' bounding box: the objects fill a small part of the frame."""
    vs, us = np.nonzero(labels >= 0)
    if vs.size == 0:
        return slice(None), slice(None)
    h, w = labels.shape
    return (slice(max(vs.min() - margin, 0), min(vs.max() + margin + 1, h)),
            slice(max(us.min() - margin, 0), min(us.max() + margin + 1, w)))


def action_axis(rows: pd.DataFrame) -> list[str]:
    """Every action any method valued at this step, once: one x position per action, the same
    for every method (each method's own candidate order would put different actions at one x)."""
    seen: dict[str, None] = {}
    for _, row in rows.iterrows():
        for label in json.loads(row["candidates"]):
            seen.setdefault(label, None)
    return list(seen)


def step_figure(rec: StepRecord, rows: pd.DataFrame, n_top: int = 3) -> Figure:
    """One step: RGB, patches, the ``n_top`` compositions (titled with their weights, objects in
    stable colours), and every method's value of every action at one x position per action.

    ``rows``: the step's rows of a counterfactual table (``values`` and ``candidates`` as JSON).
    """
    belief, percept = rec.belief, rec.percept
    box = crop_box(percept.patch_labels)
    top = np.argsort(-belief.weights, kind="stable")[:n_top]
    n_img = 2 + len(top)
    fig = new_figure(3.0 * n_img, 7.0)
    grid = fig.add_gridspec(2, n_img, height_ratios=[1, 1.3])
    images = [fig.add_subplot(grid[0, k]) for k in range(n_img)]
    images[0].imshow(rec.frame.rgb[box])
    images[0].set_title(f"step {rec.step}: RGB")
    images[1].imshow(colour_labels(percept.patch_labels, rec.frame.rgb)[box])
    images[1].set_title(f"{percept.n_patches} patches")
    for k, c in enumerate(top):
        colour_of_patch = stable_object_ids(belief.labels[c])
        objects = np.where(percept.patch_labels >= 0,
                           colour_of_patch[np.maximum(percept.patch_labels, 0)], -1)
        images[2 + k].imshow(colour_labels(objects, rec.frame.rgb)[box])
        images[2 + k].set_title(f"top {k + 1}: weight {belief.weights[c]:.2f}, "
                                f"{int(belief.labels[c].max()) + 1} objects", fontsize="medium")
    for ax in images:
        ax.axis("off")
    ax = fig.add_subplot(grid[1, :])
    actions = action_axis(rows)
    x = {label: i for i, label in enumerate(actions)}
    width = 0.8 / max(len(rows), 1)
    for j, (_, row) in enumerate(rows.iterrows()):
        values = np.asarray(json.loads(row["values"]), dtype=float)
        candidates = json.loads(row["candidates"])
        pos = np.array([x[c] for c in candidates]) + (j - (len(rows) - 1) / 2) * width
        colour = method_colour(row["method"])
        bars = ax.bar(pos, values, width, color=colour, label=f"{row['method']}: {row['action']}")
        if row["action"] in candidates:
            chosen = bars[candidates.index(row["action"])]
            chosen.set_edgecolor("black")
            chosen.set_linewidth(2)
            ax.annotate("*", (chosen.get_x() + chosen.get_width() / 2, chosen.get_height()),
                        ha="center", va="bottom", fontsize="large")
    ax.set_xticks(range(len(actions)), actions, rotation=35, ha="right", fontsize="small")
    ax.set_xlim(-0.6, len(actions) - 0.4)
    ax.axhline(0.0, color="black", linewidth=0.6)
    ax.set_ylabel("value of the action")
    ax.set_title("each method's value of every action (black edge and * = its choice)",
                 fontsize="medium")
    legend_below(ax, ncol=2)
    return fig
