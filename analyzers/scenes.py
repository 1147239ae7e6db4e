"""Scenes are the experimental unit: repeated runs of one scene are averaged before any test.

Runs of the same scene share the pile (the same drop) and differ only in solver streams, so they
are not independent samples of the scene population; pooling them as if they were would shrink
every p-value by about sqrt(runs) (pseudo-replication). Every test in ``analyzers`` therefore sees
one number per scene and method: the mean reward over that scene's runs.

A scene is named by ``(suite, scene)`` when the table has a ``suite`` column, else by ``scene``;
a table without ``scene`` (or a row whose scene is missing) has no nesting to exploit and each
such episode stands for itself. Imported sessions name their bag as the suite, so two sessions
are never taken for one scene.
"""

from __future__ import annotations

import pandas as pd

from analyzers.order import method_order


def scene_columns(table: pd.DataFrame) -> list[str]:
    """The columns that name a scene (empty: the table does not say which scene an episode ran)."""
    if "scene" not in table.columns:
        return []
    return ["suite", "scene"] if "suite" in table.columns else ["scene"]


def _name(value: object) -> str:
    """A key as text; integer-valued floats (a column with a missing scene) without ".0"."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def per_scene(table: pd.DataFrame, task: str, value: str = "reward") -> pd.DataFrame:
    """One row per (scene, method) of ``task``: the mean of ``value`` over its runs, and ``runs``.

    Without scene columns every episode is its own unit (``unit`` = the row's position).
    """
    sub = table[table["task"] == task]
    keys = scene_columns(sub)
    if not keys:
        out = sub[["method", value]].copy()
        out["unit"] = range(len(out))
        return out.assign(runs=1)[["unit", "method", value, "runs"]]
    columns = [sub[k].tolist() for k in keys]
    unit = pd.Series(["/".join(_name(v) for v in values) if not pd.isna(values[-1])
                      else f"episode {i}"  # an episode that does not say its scene: its own unit
                      for i, values in zip(sub.index, zip(*columns))],
                     index=sub.index, dtype=object)
    grouped = sub.assign(unit=unit).groupby(["unit", "method"], sort=True)[value]
    out = grouped.agg(["mean", "size"]).reset_index().rename(columns={"mean": value,
                                                                      "size": "runs"})
    return out


def scene_groups(table: pd.DataFrame, task: str, value: str = "reward"
                 ) -> dict[str, pd.Series]:
    """Per method (paper order): its scene means, indexed by scene; what the unpaired tests see."""
    long = per_scene(table, task, value)
    return {m: long.loc[long["method"] == m].set_index("unit")[value].astype(float)
            for m in method_order(long["method"].unique())}


def paired_scenes(table: pd.DataFrame, task: str, value: str = "reward"
                  ) -> tuple[pd.DataFrame | None, str]:
    """Scenes x methods of scene means when every method ran on the same scenes, else the reason.

    Paired means the same scene set for every method (a folder where methods ran on different
    scenes is analysed unpaired only); at least two methods and two scenes.
    """
    if not scene_columns(table[table["task"] == task]):
        return None, "the episodes table has no scene column"
    groups = scene_groups(table, task, value)
    if len(groups) < 2:
        return None, "fewer than two methods"
    sets = {m: set(g.index) for m, g in groups.items()}
    first = next(iter(sets.values()))
    if any(s != first for s in sets.values()):
        return None, "the methods ran on different scenes"
    if len(first) < 2:
        return None, "fewer than two scenes"
    wide = pd.DataFrame(groups).sort_index()
    wide.index.name = "scene"
    return wide, ""
