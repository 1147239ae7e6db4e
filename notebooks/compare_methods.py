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
# computed here when missing). The defaults are the sample episode in the installed checkout's
# `datasets/episodes/` (found from the package, so the notebook runs from any folder); set
# `OBJCOMP_EPISODE` or `OBJCOMP_SAMPLE_DIR` to look at another one. The recording is read through
# the query API (`objcomp_replay.replay.query`, columns in `docs/query.md`).

# %% tags=["parameters"]
import os
from pathlib import Path

import objcomp_replay

REPO = Path(objcomp_replay.__file__).resolve().parents[1]
SAMPLES = Path(os.environ.get("OBJCOMP_SAMPLE_DIR", REPO / "datasets" / "episodes"))
if os.environ.get("OBJCOMP_EPISODE"):
    EPISODE = Path(os.environ["OBJCOMP_EPISODE"])
else:
    found = sorted(SAMPLES.glob("*.mcap"))
    if not found:
        raise FileNotFoundError(f"no .mcap recording in {SAMPLES}; set OBJCOMP_EPISODE or "
                                "OBJCOMP_SAMPLE_DIR")
    EPISODE = found[0]
TABLE = EPISODE.with_suffix(".counterfactual.parquet")
TOP_COMPOSITIONS = 3

# %%
import io
import json

import numpy as np
import pandas as pd
from IPython.display import Image, Markdown, display

from analyzers.decisions import agreement_matrix, agreement_with_executed, disagreements, finished_early
from analyzers.plots import legend_below, method_colour, new_figure, plot_agreement, plot_running_times
from analyzers.step_figure import step_figure
from analyzers.timing import ALL_STAGES, mean_step_timings
from objcomp_replay.replay.counterfactual import counterfactual_episode
from objcomp_replay.replay.query import Recordings
from objcomp_replay.replay.reader import EpisodeReader
from objcomp_replay.methods import names as method_names


def show(fig) -> None:
    """Render a matplotlib Figure as PNG (works with any backend, including Agg)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    display(Image(buf.getvalue()))


recs = Recordings([EPISODE])
episode = recs.episodes.iloc[0]
reader = EpisodeReader(EPISODE)  # the images and beliefs of each step, for the figures below
config = reader.config
records = list(reader.steps())
print(f"{EPISODE.name}: task {episode['task']}, executed method {episode['method']}, "
      f"{len(records)} step(s), {episode['width']}x{episode['height']}"
      + (f" (cut: {episode['cut_reason']})" if episode["truncated"] else ""))
recs.steps[["step", "n_patches", "n_compositions", "entropy", "top_prob", "action", "value",
            "reward"]]

# %%
if TABLE.exists():
    cf = pd.read_parquet(TABLE)
else:
    cf = counterfactual_episode(EPISODE, method_names()).table
cf[["step", "method", "action", "value", "stop", "agrees", "value_of_executed"]]

# %% [markdown]
# ## Per time step: what was seen, believed and chosen

# %%
for rec in records:
    rows = cf[cf["step"] == rec.step]
    show(step_figure(rec, rows, TOP_COMPOSITIONS))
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
fig = new_figure(11, 4.5)
ax1, ax2 = fig.subplots(1, 2)
plot_agreement(agreement_matrix(cf), ax1)
plot_running_times(mean_step_timings(recs.timings, ALL_STAGES), ax2)
ax2.set_title(f"running time per step ({config.method})")
ax2.set_xlabel("time step")
legend_below(ax2, ncol=3, title="stage")
show(fig)

# %%
fig = new_figure(6, 3.5)
ax = fig.subplots()
for method, grp in cf.groupby("method", sort=False):
    ax.plot(grp["step"], grp["value"], marker="o", label=method, color=method_colour(method))
ax.set_xlabel("step")
ax.set_xticks(sorted(cf["step"].unique()))
ax.set_ylabel("value of the chosen action")
legend_below(ax, ncol=2)
show(fig)
