"""Running time per step and stage, the data of the paper's fig:running_times.

Episode tables hold only per-episode averages; the per-step picture needs the timings every
StepRecord carries; the rows come from ``replay.query.step_timing_rows`` (the query API's
``timings`` table), these helpers summarise them.
"""

from __future__ import annotations

import pandas as pd

from analyzers.order import method_order
from objcomp_replay.errors import InputError

# The paper splits a step into pre-processing, segmentation, belief and solver; ours are named
# after the loop's stages. Render/execute/record are the simulator's and the recorder's cost.
COMPUTE_STAGES = ("perceive", "belief", "decide")
ALL_STAGES = ("render", "perceive", "belief", "decide", "execute", "record")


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
