"""Running time per step and stage, the data of the paper's fig:running_times.

Episode tables hold only per-episode averages; the per-step picture needs the timings every
StepRecord carries, so these helpers take records (from a reader) or rows already extracted.
"""

from __future__ import annotations

from collections.abc import Iterable

import pandas as pd

from analyzers.rewards import method_order
from objcomp_replay.errors import InputError
from objcomp_replay.types import StepRecord

# The paper splits a step into pre-processing, segmentation, belief and solver; ours are named
# after the loop's stages. Render/execute/record are the simulator's and the recorder's cost.
COMPUTE_STAGES = ("perceive", "belief", "decide")
ALL_STAGES = ("render", "perceive", "belief", "decide", "execute", "record")


def step_timing_rows(records: Iterable[StepRecord], *, episode: str, method: str
                     ) -> list[dict[str, object]]:
    """Long-form rows (episode, method, step, stage, seconds) of one episode's records."""
    rows: list[dict[str, object]] = []
    for rec in records:
        for stage, seconds in sorted(rec.timings.items()):
            rows.append({"episode": episode, "method": method, "step": int(rec.step),
                         "stage": stage, "seconds": float(seconds)})
    return rows


def mean_step_timings(long: pd.DataFrame, stages: tuple[str, ...] = COMPUTE_STAGES
                      ) -> pd.DataFrame:
    """Mean seconds per (method, step) and stage over episodes: rows (method, step), columns stages.

    A stage an episode did not run at a step (e.g. no execution after a stop) counts as zero.
    """
    needed = {"episode", "method", "step", "stage", "seconds"}
    if not needed <= set(long.columns):
        raise InputError(f"timing table needs columns {', '.join(sorted(needed))}")
    sub = long[long["stage"].isin(stages)]
    if sub.empty:
        return pd.DataFrame(columns=list(stages))
    per_episode = sub.pivot_table(index=["method", "episode", "step"], columns="stage",
                                  values="seconds", aggfunc="sum", fill_value=0.0)
    per_episode = per_episode.reindex(columns=list(stages), fill_value=0.0)
    mean = per_episode.groupby(level=["method", "step"]).mean()
    order = method_order(mean.index.get_level_values("method").unique())
    mean = mean.reindex(sorted(mean.index, key=lambda k: (order.index(k[0]), k[1])))
    mean.index = pd.MultiIndex.from_tuples(mean.index, names=["method", "step"])
    return mean
