"""A folder of recordings as pandas tables: episodes, steps, decisions, candidates, beliefs,
outcomes, timings — without writing a reader.

    from objcomp_replay.replay.query import Recordings
    recs = Recordings("results/", workers=2)
    recs.episodes                      # one row per recording (cheap: config and summary only)
    recs.steps.groupby("method")["entropy"].mean()
    recs.candidates.query("chosen")    # every executed action with its value

The columns of every table are documented in docs/query.md (and in ``COLUMNS`` below, which the
tests hold the tables to). Tables are built lazily: ``episodes`` reads only each file's config,
lineage and summary; the first access to any per-step table decodes every recording once (in
``workers`` processes, one recording per task) and builds all per-step tables from that pass, so
asking for ``steps`` and then ``timings`` reads the files once. A damaged recording contributes
its complete steps; ``problems`` lists what could not be read and why.

Every per-step table has ``episode`` (the file stem; the relative path where stems repeat) and
``step`` as its key, so tables join on ``["episode", "step"]``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from objcomp_replay.types import StepRecord

COLUMNS: dict[str, tuple[str, ...]] = {
    "episodes": ("episode", "path", "recording_id", "task", "method", "suite", "scene", "seed",
                 "max_steps", "width", "height", "camera_noise", "software_version",
                 "schema_version", "n_steps", "total_reward", "truncated", "cut_reason",
                 "lineage_kind", "parent_file", "parent_step", "parent_recording_id"),
    "steps": ("episode", "method", "step", "sim_time", "n_patches", "n_edges", "n_compositions",
              "n_hypotheses", "entropy", "top_prob", "ess_min", "cftp_coalesced", "action",
              "value", "stop", "reward", "cumulative_reward", "step_seconds"),
    "decisions": ("episode", "method", "step", "action", "kind", "target", "destination",
                  "hypothesis", "value", "stop", "n_candidates", "seed"),
    "candidates": ("episode", "method", "step", "candidate", "action", "kind", "target",
                   "destination", "value", "chosen", "rank"),
    "beliefs": ("episode", "step", "rank", "composition", "weight", "n_objects"),
    "outcomes": ("episode", "method", "step", "executed", "success", "stopped", "destination",
                 "n_lifted", "lifted_bodies", "reward", "sim_time"),
    "timings": ("episode", "method", "step", "stage", "seconds"),
}
STEP_TABLES = ("steps", "decisions", "candidates", "beliefs", "outcomes", "timings")


# ------------------------------------------------------------------ per recording (worker side)

def episode_names(paths: list[Path]) -> list[str]:
    """File stems, or for stems that occur more than once the path relative to the common folder
    (without suffix): the ``episode`` key must be unique within one ``Recordings``."""
    stems = [p.stem for p in paths]
    if len(set(stems)) == len(stems):
        return stems
    root = Path(os.path.commonpath([str(p.resolve().parent) for p in paths]))
    return [str(p.resolve().relative_to(root).with_suffix("")) if stems.count(p.stem) > 1
            else p.stem for p in paths]


def _episode_row(item: tuple[Path, str]) -> dict[str, object]:
    from objcomp_replay.replay.reader import EpisodeReader
    from recorders.lineage import read_lineage, recording_id

    path, name = item
    reader = EpisodeReader(path)
    c = reader.config
    lineage = read_lineage(path)
    summary = reader.summary or {}
    total = summary.get("total_reward")
    return {"episode": name, "path": str(path), "recording_id": recording_id(c, lineage),
            "task": c.task, "method": c.method, "suite": c.suite, "scene": c.scene_index,
            "seed": c.seed, "max_steps": c.max_steps, "width": c.width, "height": c.height,
            "camera_noise": c.camera_noise, "software_version": c.software_version,
            "schema_version": reader.schema_version, "n_steps": reader.n_steps,
            "total_reward": float(total) if isinstance(total, (int, float)) else np.nan,
            "truncated": reader.truncated, "cut_reason": reader.cut_reason,
            "lineage_kind": lineage.kind if lineage else "",
            "parent_file": lineage.parent_file if lineage else "",
            "parent_step": lineage.parent_step if lineage else -1,
            "parent_recording_id": lineage.parent_recording_id if lineage else ""}


def step_timing_rows(records: Iterable[StepRecord], *, episode: str, method: str
                     ) -> list[dict[str, object]]:
    """Long-form rows (episode, method, step, stage, seconds) of one episode's records."""
    rows: list[dict[str, object]] = []
    for rec in records:
        for stage, seconds in sorted(rec.timings.items()):
            rows.append({"episode": episode, "method": method, "step": int(rec.step),
                         "stage": stage, "seconds": float(seconds)})
    return rows


def step_table_rows(rec: StepRecord, episode: str, method: str, cumulative: float
                    ) -> dict[str, list[dict[str, object]]]:
    """The rows one step contributes to each per-step table."""
    b, d, o = rec.belief, rec.decision, rec.outcome
    w = np.asarray(b.weights, dtype=np.float64)
    stats = b.stats if isinstance(b.stats, dict) else {}
    reward = float(o.reward) if o is not None else 0.0
    key = {"episode": episode, "method": method, "step": int(rec.step)}
    ess = stats.get("ess_min")
    steps = {**key, "sim_time": float(rec.frame.stamp), "n_patches": rec.percept.n_patches,
             "n_edges": len(rec.percept.edges), "n_compositions": int(w.size),
             "n_hypotheses": len(b.hypotheses), "entropy": b.entropy() if w.size else np.nan,
             "top_prob": float(w.max()) if w.size else np.nan,
             "ess_min": float(ess) if isinstance(ess, (int, float)) else np.nan,
             "cftp_coalesced": bool(stats.get("cftp_coalesced", False)),
             "action": d.action.label, "value": float(d.value), "stop": bool(d.stop),
             "reward": reward, "cumulative_reward": cumulative + reward,
             "step_seconds": float(sum(rec.timings.values()))}
    hyp = (list(b.hypotheses[d.action.target])
           if d.action.kind == "grasp" and 0 <= d.action.target < len(b.hypotheses) else [])
    decisions = {**key, "action": d.action.label, "kind": d.action.kind,
                 "target": int(d.action.target), "destination": d.action.destination,
                 "hypothesis": json.dumps(hyp), "value": float(d.value), "stop": bool(d.stop),
                 "n_candidates": len(d.candidates), "seed": int(d.seed)}
    values = np.asarray(d.values, dtype=np.float64)
    order = np.argsort(-values, kind="stable")
    rank = np.empty(len(values), np.int64)
    rank[order] = np.arange(1, len(values) + 1)
    candidates = [{**key, "candidate": i, "action": a.label, "kind": a.kind,
                   "target": int(a.target), "destination": a.destination,
                   "value": float(values[i]), "chosen": a == d.action, "rank": int(rank[i])}
                  for i, a in enumerate(d.candidates)]
    border = np.argsort(-w, kind="stable")
    labels = np.asarray(b.labels)
    beliefs = [{"episode": episode, "step": int(rec.step), "rank": r + 1, "composition": int(c),
                "weight": float(w[c]),
                "n_objects": int(labels[c].max()) + 1 if labels.shape[1] else 0}
               for r, c in enumerate(border)]
    outcomes = {**key, "executed": o is not None,
                "success": bool(o.success) if o is not None else False,
                "stopped": bool(o.stopped) if o is not None else False,
                "destination": o.destination if o is not None else "",
                "n_lifted": len(o.lifted_bodies) if o is not None else 0,
                "lifted_bodies": json.dumps([int(x) for x in o.lifted_bodies]) if o else "[]",
                "reward": reward, "sim_time": float(o.sim_time) if o is not None else np.nan}
    return {"steps": [steps], "decisions": [decisions], "candidates": candidates,
            "beliefs": beliefs, "outcomes": [outcomes],
            "timings": step_timing_rows([rec], episode=episode, method=method)}


def load_recording(item: tuple[Path, str]) -> tuple[dict[str, pd.DataFrame], str]:
    """Every per-step table of one recording (``item``: its path and ``episode`` name), and a
    problem description ("" when whole)."""
    from objcomp_replay.errors import RecordingError
    from objcomp_replay.replay.reader import EpisodeReader

    path, name = item
    reader = EpisodeReader(path)
    rows: dict[str, list[dict[str, object]]] = {name: [] for name in STEP_TABLES}
    cumulative = 0.0
    problem = reader.cut_reason if reader.truncated else ""
    try:
        for rec in reader.steps():
            for table, part in step_table_rows(rec, name, reader.config.method,
                                               cumulative).items():
                rows[table].extend(part)
            cumulative = float(rows["steps"][-1]["cumulative_reward"])  # type: ignore[arg-type]
    except RecordingError as exc:
        problem = f"{exc}; its complete steps are in the tables"
    return {t: pd.DataFrame(r, columns=list(COLUMNS[t])) for t, r in rows.items()}, problem


# ------------------------------------------------------------------ the folder

class _StepTable:
    """``Recordings.<name>``: the per-step table ``name`` (see ``COLUMNS``), loaded lazily."""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, obj: Recordings | None, objtype: type | None = None) -> Any:
        return self if obj is None else obj._load_steps()[self.name]


@dataclass
class Recordings:
    """Recordings under a folder (any depth), a single file, or an explicit list of files."""

    source: str | Path | Iterable[str | Path]
    workers: int = 1
    problems: list[str] = field(default_factory=list)  # recordings (partly) unreadable, and why
    # ``episode`` keys of the recordings whose per-step tables are missing or partial
    damaged: set[str] = field(default_factory=set)

    def __post_init__(self) -> None:
        from objcomp_replay.replay.parallel import episode_paths

        if isinstance(self.source, (str, Path)):
            self.paths = episode_paths(self.source)
        else:
            self.paths = [Path(p) for p in self.source]
        self.names = episode_names(self.paths) if self.paths else []
        self._items = list(zip(self.paths, self.names))
        self._episodes: pd.DataFrame | None = None
        self._tables: dict[str, pd.DataFrame] | None = None

    # -------------------------------------------------------------- tables

    @property
    def episodes(self) -> pd.DataFrame:
        if self._episodes is None:
            from objcomp_replay.replay.parallel import map_recordings

            rows = []
            for (path, _), row, err in map_recordings(_episode_row, self._items, workers=self.workers):
                if row is None:
                    self.problems.append(f"{Path(path).name}: {err}")
                else:
                    rows.append(row)
            self._episodes = pd.DataFrame(rows, columns=list(COLUMNS["episodes"]))
        return self._episodes

    def _load_steps(self) -> dict[str, pd.DataFrame]:
        if self._tables is None:
            from objcomp_replay.replay.parallel import map_recordings

            parts: dict[str, list[pd.DataFrame]] = {name: [] for name in STEP_TABLES}
            for (path, name), res, err in map_recordings(load_recording, self._items,
                                                         workers=self.workers):
                if res is None:
                    self.problems.append(f"{Path(path).name}: {err}")
                    self.damaged.add(name)
                    continue
                tables, problem = res
                if problem:
                    self.problems.append(f"{Path(path).name}: {problem}")
                    self.damaged.add(name)
                for name in STEP_TABLES:
                    if not tables[name].empty:
                        parts[name].append(tables[name])
            self._tables = {
                name: (pd.concat(parts[name], ignore_index=True) if parts[name] else
                       pd.DataFrame(columns=list(COLUMNS[name])))
                for name in STEP_TABLES}
        return self._tables

    # the per-step tables, each built on first access (all from one pass over the files)
    steps = _StepTable()
    decisions = _StepTable()
    candidates = _StepTable()
    beliefs = _StepTable()
    outcomes = _StepTable()
    timings = _StepTable()

    def table(self, name: str) -> pd.DataFrame:
        """A table by name (one of ``COLUMNS``)."""
        if name == "episodes":
            return self.episodes
        if name not in STEP_TABLES:
            raise KeyError(f"no table {name!r}; tables: {', '.join(COLUMNS)}")
        return self._load_steps()[name]
