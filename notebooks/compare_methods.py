# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Comparing methods' decisions on a recorded episode
#
# The paper compared methods by running one on the robot and printing what the other would have
# done on the same belief. Here that is routine: load a recording, its counterfactual table
# (`objcomp-replay counterfactual EPISODE --methods all --out TABLE`), and look per time step at
# the frame with its patches, the most probable compositions, every method's choice and value,
# and where and why they disagree. The summary plots at the end are the ones `compare` draws.
#
# Parameters: `EPISODE` (a `.mcap` written by `simulate`) and `TABLE` (its counterfactual table;
# computed here when missing). The defaults are the sample episode in `../datasets/episodes/`.

# %% tags=["parameters"]
import os
from pathlib import Path

SAMPLES = Path(os.environ.get("OBJCOMP_SAMPLE_DIR", "../datasets/episodes"))
EPISODE = Path(os.environ.get("OBJCOMP_EPISODE", "")) if os.environ.get("OBJCOMP_EPISODE") else \
    sorted(SAMPLES.glob("*.mcap"))[0]
TABLE = EPISODE.with_suffix(".counterfactual.parquet")
TOP_COMPOSITIONS = 3

# %%
import io
import json

import numpy as np
import pandas as pd
from IPython.display import Image, Markdown, display

from analyzers.decisions import agreement_matrix, agreement_with_executed, disagreements, finished_early
from analyzers.plots import new_figure, plot_agreement, plot_running_times
from analyzers.timing import ALL_STAGES, mean_step_timings, step_timing_rows
from objcomp_replay.replay.counterfactual import counterfactual_episode
from objcomp_replay.replay.reader import EpisodeReader
from objcomp_replay.types import METHODS


def show(fig) -> None:
    """Render a matplotlib Figure as PNG (works with any backend, including Agg)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    display(Image(buf.getvalue()))


reader = EpisodeReader(EPISODE)
config = reader.config
records = list(reader.steps())
print(f"{EPISODE.name}: task {config.task}, executed method {config.method}, "
      f"{len(records)} step(s), {config.width}x{config.height}"
      + (f" (cut: {reader.cut_reason})" if reader.truncated else ""))

# %%
if TABLE.exists():
    cf = pd.read_parquet(TABLE)
else:
    cf = counterfactual_episode(EPISODE, list(METHODS)).table
cf[["step", "method", "action", "value", "stop", "agrees", "value_of_executed"]]

# %% [markdown]
# ## Per time step: what was seen, believed and chosen

# %%
rng = np.random.default_rng(0)  # colours only
palette = rng.integers(40, 255, size=(512, 3)).astype(np.uint8)


def colour_labels(labels: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    """Blend a label image (-1 = none) over the RGB frame."""
    out = rgb.copy()
    inside = labels >= 0
    out[inside] = (0.35 * rgb[inside] + 0.65 * palette[labels[inside] % len(palette)]).astype(np.uint8)
    return out


def crop_box(labels: np.ndarray, margin: int = 12) -> tuple[slice, slice]:
    """The patches' bounding box: the objects fill a small part of the frame."""
    vs, us = np.nonzero(labels >= 0)
    if vs.size == 0:
        return slice(None), slice(None)
    h, w = labels.shape
    return (slice(max(vs.min() - margin, 0), min(vs.max() + margin + 1, h)),
            slice(max(us.min() - margin, 0), min(us.max() + margin + 1, w)))


def step_figure(rec, rows: pd.DataFrame):
    belief, percept = rec.belief, rec.percept
    box = crop_box(percept.patch_labels)
    top = np.argsort(-belief.weights, kind="stable")[:TOP_COMPOSITIONS]
    n_img = 2 + len(top)
    fig = new_figure(3.0 * n_img, 5.6)
    axes = fig.subplots(2, n_img, squeeze=False)
    axes[0, 0].imshow(rec.frame.rgb[box])
    axes[0, 0].set_title(f"step {rec.step}: RGB")
    axes[0, 1].imshow(colour_labels(percept.patch_labels, rec.frame.rgb)[box])
    axes[0, 1].set_title(f"{percept.n_patches} patches")
    for k, c in enumerate(top):
        objects = np.where(percept.patch_labels >= 0,
                           belief.labels[c][np.maximum(percept.patch_labels, 0)], -1)
        axes[0, 2 + k].imshow(colour_labels(objects, rec.frame.rgb)[box])
        axes[0, 2 + k].set_title(f"composition {c}: w={belief.weights[c]:.2f}")
    for ax in axes[0]:
        ax.axis("off")
    gs = axes[1, 0].get_gridspec()
    for ax in axes[1]:
        ax.remove()
    ax = fig.add_subplot(gs[1, :])
    width = 0.8 / max(len(rows), 1)
    for j, (_, row) in enumerate(rows.iterrows()):
        values = np.asarray(json.loads(row["values"]))
        x = np.arange(values.size) + (j - (len(rows) - 1) / 2) * width
        bars = ax.bar(x, values, width, label=f"{row['method']}: {row['action']}")
        candidates = json.loads(row["candidates"])
        if row["action"] in candidates:
            chosen = bars[candidates.index(row["action"])]
            chosen.set_edgecolor("black")
            chosen.set_linewidth(2)
    ax.set_ylabel("value of each candidate")
    ax.set_xlabel("candidate index (each method's own list; black edge = its choice)")
    ax.legend(fontsize="x-small")
    return fig


for rec in records:
    rows = cf[cf["step"] == rec.step]
    show(step_figure(rec, rows))
    executed = rec.decision.action.label
    outcome = rec.outcome
    lines = [f"**step {rec.step}** executed by {config.method}: `{executed}`"
             + (f", reward {outcome.reward:+.0f}, {'success' if outcome.success else 'failure'}"
                if outcome is not None and not outcome.stopped else "")]
    for _, row in rows.iterrows():
        if row["agrees"]:
            lines.append(f"- {row['method']} agrees (value {row['value']:.3f})")
        else:
            gap = row["value"] - row["value_of_executed"]
            why = (f"it values its choice {gap:+.3f} above the executed action"
                   if np.isfinite(gap) else "the executed action is not among its candidates")
            lines.append(f"- {row['method']} would `{row['action']}` "
                         f"({row['action_key']}, value {row['value']:.3f}): {why}")
    display(Markdown("\n".join(lines)))

# %% [markdown]
# ## Summary

# %%
display(agreement_with_executed(cf))
display(finished_early(cf))
disagreements(cf)[["step", "method", "action", "executed_action", "value", "value_gap"]]

# %%
timings = pd.DataFrame(step_timing_rows(records, episode=EPISODE.stem, method=config.method))
fig = new_figure(11, 4)
ax1, ax2 = fig.subplots(1, 2)
plot_agreement(agreement_matrix(cf), ax1)
plot_running_times(mean_step_timings(timings, ALL_STAGES), ax2)
ax2.set_title(f"running time per step ({config.method})")
show(fig)

# %%
fig = new_figure(6, 3.5)
ax = fig.subplots()
for method, grp in cf.groupby("method", sort=False):
    ax.plot(grp["step"], grp["value"], marker="o", label=method)
ax.set_xlabel("step")
ax.set_ylabel("value of the chosen action")
ax.legend(fontsize="small")
show(fig)
