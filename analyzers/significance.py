"""The tests the paper used: Kruskal-Wallis across methods, Conover post-hoc, one-sided Mann-Whitney U.

Rank tests because rewards are small integers with many ties and no reason to be normal. A test
that has no answer (one method, identical rewards everywhere) returns NaN with the reason rather
than raising: a comparison report should still show everything else.

These are unpaired tests, kept so the paper's p-values have a like-for-like counterpart; where
every method ran on the same scenes, ``analyzers.paired`` is the analysis the design supports.
Their samples are scenes, not episodes: the runs of a scene are averaged first
(``analyzers.scenes``), so ``--runs R`` never adds independent samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import scikit_posthocs as sp
from scipy import stats

from analyzers.order import method_order
from analyzers.rewards import check_episode_table
from analyzers.scenes import scene_groups


@dataclass
class KruskalConover:
    """Kruskal-Wallis over all methods of one task, and the pairwise Conover p-values after it."""

    task: str
    methods: list[str]
    statistic: float
    p_value: float
    conover: pd.DataFrame  # methods x methods adjusted p-values (empty when not computed)
    p_adjust: str
    note: str = ""


@dataclass
class MannWhitney:
    """One-sided Mann-Whitney U: H1 is that ``greater`` earns more reward than ``less``."""

    task: str
    greater: str
    less: str
    statistic: float
    p_value: float
    n_greater: int
    n_less: int
    note: str = ""


def _groups(table: pd.DataFrame, task: str) -> dict[str, np.ndarray]:
    """Per method its samples: one mean reward per scene (runs of a scene are one sample)."""
    return {m: g.to_numpy(dtype=np.float64) for m, g in scene_groups(table, task).items()}


def kruskal_conover(table: pd.DataFrame, task: str, *, p_adjust: str = "holm") -> KruskalConover:
    """Kruskal-Wallis then, when there are three or more methods, Conover with ``p_adjust`` correction."""
    check_episode_table(table)
    groups = {m: g for m, g in _groups(table, task).items() if g.size}
    methods = list(groups)
    nan = float("nan")
    if len(methods) < 2:
        return KruskalConover(task, methods, nan, nan, pd.DataFrame(), p_adjust,
                              note="fewer than two methods")
    values = np.concatenate(list(groups.values()))
    if np.all(values == values[0]):
        return KruskalConover(task, methods, nan, nan, pd.DataFrame(), p_adjust,
                              note="all rewards identical")
    h, p = stats.kruskal(*groups.values())
    long = pd.DataFrame({"reward": values,
                         "method": np.repeat(methods, [g.size for g in groups.values()])})
    conover = sp.posthoc_conover(long, val_col="reward", group_col="method", p_adjust=p_adjust)
    conover = conover.loc[methods, methods]
    return KruskalConover(task, methods, float(h), float(p), conover, p_adjust)


def mann_whitney_one_sided(table: pd.DataFrame, task: str, greater: str, less: str
                           ) -> MannWhitney:
    """One-sided U test of ``greater`` > ``less`` on the rewards of one task (the paper's clearing test)."""
    check_episode_table(table)
    groups = _groups(table, task)
    a = groups.get(greater, np.zeros(0))
    b = groups.get(less, np.zeros(0))
    nan = float("nan")
    if a.size == 0 or b.size == 0:
        return MannWhitney(task, greater, less, nan, nan, int(a.size), int(b.size),
                           note="a method has no episodes")
    u, p = stats.mannwhitneyu(a, b, alternative="greater")
    return MannWhitney(task, greater, less, float(u), float(p), int(a.size), int(b.size))


@dataclass
class SignificanceReport:
    """Every test of a comparison, as data frames for display and as the raw results."""

    kruskal: list[KruskalConover] = field(default_factory=list)
    mann_whitney: list[MannWhitney] = field(default_factory=list)

    def kruskal_table(self) -> pd.DataFrame:
        return pd.DataFrame([{"task": k.task, "methods": len(k.methods), "H": k.statistic,
                              "p_value": k.p_value, "note": k.note} for k in self.kruskal])

    def mann_whitney_table(self) -> pd.DataFrame:
        return pd.DataFrame([{"task": m.task, "greater": m.greater, "less": m.less,
                              "U": m.statistic, "p_value": m.p_value, "n_greater": m.n_greater,
                              "n_less": m.n_less, "note": m.note} for m in self.mann_whitney])


def significance_tests(table: pd.DataFrame, *, p_adjust: str = "holm") -> SignificanceReport:
    """Per task: Kruskal-Wallis (+ Conover) over all methods, and a one-sided U test for each pair.

    The U tests take the registry's order as the hypothesis (a method later in ``method_order``,
    i.e. of a larger ``Method.order``, earns more),
    fixed before looking at the data, so their p-values mean what they say.
    """
    check_episode_table(table)
    report = SignificanceReport()
    for task in sorted(table["task"].unique()):
        report.kruskal.append(kruskal_conover(table, task, p_adjust=p_adjust))
        methods = method_order(table.loc[table["task"] == task, "method"].unique())
        for i, less in enumerate(methods):
            for greater in methods[i + 1:]:
                report.mann_whitney.append(mann_whitney_one_sided(table, task, greater, less))
    return report
