"""Comparisons of methods' decisions from counterfactual tables: agreement and "would have finished early".

The paper ran one method on the robot and printed what the other would have done on the same
belief, then counted how often a method would have stopped while grasps were still available.
A counterfactual table (one row per episode, step and method, see ``objcomp_replay.replay
.counterfactual``) holds exactly that, for any number of methods and recordings.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from analyzers.order import method_order
from objcomp_replay.errors import InputError

REQUIRED_CF_COLUMNS = ("step", "method", "action", "value", "stop", "agrees")


def check_counterfactual_table(cf: pd.DataFrame) -> None:
    missing = [c for c in REQUIRED_CF_COLUMNS if c not in cf.columns]
    if missing:
        raise InputError(f"counterfactual table lacks column(s) {', '.join(missing)}")


def _with_episode(cf: pd.DataFrame) -> pd.DataFrame:
    """Tables of a single recording may lack the episode column; treat them as one episode."""
    if "episode" in cf.columns:
        return cf
    return cf.assign(episode="")


def agreement_matrix(cf: pd.DataFrame) -> pd.DataFrame:
    """Share of steps at which two methods choose the same action (methods x methods, diagonal 1).

    Only steps where both methods have a row count; NaN when two methods never share a step.
    Actions are compared by ``action_key`` (what is grasped, independent of hypothesis numbering)
    when the table has it, else by the ``action`` label.
    """
    check_counterfactual_table(cf)
    cf = _with_episode(cf)
    column = "action_key" if "action_key" in cf.columns else "action"
    wide = cf.pivot_table(index=["episode", "step"], columns="method", values=column,
                          aggfunc="first")
    return agreement_of_choices(wide)


def agreement_of_choices(wide: pd.DataFrame) -> pd.DataFrame:
    """Share of rows (decision points) at which two columns (methods) hold the same choice;
    a method's missing entries (NaN) leave those rows out of its pairs."""
    methods = method_order(wide.columns)
    out = pd.DataFrame(np.nan, index=pd.Index(methods, name="method"),
                       columns=pd.Index(methods, name="other"))
    for a in methods:
        for b in methods:
            both = wide[a].notna() & wide[b].notna()
            if both.any():
                out.loc[a, b] = float((wide.loc[both, a] == wide.loc[both, b]).mean())
    return out


def agreement_with_executed(cf: pd.DataFrame) -> pd.DataFrame:
    """Per method: at how many steps of *other* methods' episodes it would have done the same.

    Rows where the method is the one that ran the episode agree by construction (the replay
    reproduces it) and are counted apart in ``own_steps``, so ``agreement`` is a counterfactual
    share only. Tables without ``executed_method`` count every row.
    """
    check_counterfactual_table(cf)
    rows = []
    for method in method_order(cf["method"].unique()):
        sub = cf[cf["method"] == method]
        own = (sub["executed_method"] == method) if "executed_method" in sub.columns else \
            pd.Series(False, index=sub.index)
        other = sub[~own]
        rows.append({"method": method, "steps": len(other), "agrees": int(other["agrees"].sum()),
                     "agreement": float(other["agrees"].mean()) if len(other) else float("nan"),
                     "own_steps": int(own.sum()),
                     "own_agree": bool(sub.loc[own, "agrees"].all()) if own.any() else True})
    return pd.DataFrame(rows)


def finished_early(cf: pd.DataFrame) -> pd.DataFrame:
    """Per method: how often it would have stopped while the executed method went on grasping.

    ``early_steps`` counts steps, ``early_episodes`` recordings with at least one such step (the
    paper's count: "would have finished early 10 times, that is, in every scene"). The executed
    method going on is the evidence that graspable objects were still available.
    """
    check_counterfactual_table(cf)
    cf = _with_episode(cf)
    executed_stop = _executed_stop(cf)
    early = cf["stop"].astype(bool) & ~executed_stop
    rows = []
    for method in method_order(cf["method"].unique()):
        mask = cf["method"] == method
        rows.append({"method": method, "episodes": int(cf.loc[mask, "episode"].nunique()),
                     "steps": int(mask.sum()), "early_steps": int((early & mask).sum()),
                     "early_episodes": int(cf.loc[early & mask, "episode"].nunique())})
    return pd.DataFrame(rows)


def _executed_stop(cf: pd.DataFrame) -> pd.Series:
    """Whether the executed action at each row's step was a stop."""
    if "executed_action" in cf.columns:
        return cf["executed_action"].astype(str) == "stop"
    if "executed_method" in cf.columns:
        own = cf[cf["method"] == cf["executed_method"]].set_index(["episode", "step"])["stop"]
        keys = pd.MultiIndex.from_frame(cf[["episode", "step"]])
        return pd.Series(own.reindex(keys).fillna(False).astype(bool).to_numpy(), index=cf.index)
    raise InputError("counterfactual table needs column executed_action or executed_method")


def disagreements(cf: pd.DataFrame) -> pd.DataFrame:
    """Rows whose action differs from the executed one, with the executed action's value alongside.

    ``value_gap`` is the method's own value for its choice minus its value for the executed action
    (when the executed action was among its candidates): how strongly it preferred to differ.
    """
    check_counterfactual_table(cf)
    out = cf.loc[~cf["agrees"].astype(bool)].copy()
    if "value_of_executed" in out.columns:
        out["value_gap"] = out["value"] - out["value_of_executed"]
    return out.reset_index(drop=True)


def branch_effects(branches: pd.DataFrame, level: float = 0.95) -> pd.DataFrame:
    """Mean counterfactual effect of switching method at a step, with its CI, from branch tables.

    The effect of one branch is its reward from the step on minus the recording's; the mean over
    runs and recordings is what switching to that method at that step would have changed.
    """
    from analyzers.rewards import mean_ci

    needed = {"source_method", "method", "at_step", "effect"}
    if branches.empty:
        return pd.DataFrame()
    if not needed <= set(branches.columns):
        raise InputError(f"branch table needs columns {', '.join(sorted(needed))}")
    rows = []
    for (src, method, at), grp in branches.groupby(["source_method", "method", "at_step"],
                                                    sort=True):
        mean, low, high = mean_ci(grp["effect"].to_numpy(dtype=float), level)
        rows.append({"source_method": src, "method": method, "at_step": int(at),
                     "branches": len(grp), "effect_mean": mean, "effect_ci_low": low,
                     "effect_ci_high": high})
    return pd.DataFrame(rows)
