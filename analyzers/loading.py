"""Finding the tables of a results folder: episodes tables, counterfactual tables, step timings.

A folder is whatever ``simulate``/``counterfactual`` wrote, possibly several runs in sub-folders;
tables are recognised by their columns rather than their names, so a user may name the
counterfactual output as they like.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq

from analyzers.decisions import REQUIRED_CF_COLUMNS
from analyzers.rewards import REQUIRED_EPISODE_COLUMNS
from analyzers.timing import step_timing_rows

EPISODES_TABLE = "episodes.parquet"
BRANCHES_TABLE = "branches.parquet"


def read_table(path: Path) -> pd.DataFrame:
    """A parquet or csv table, by suffix."""
    path = Path(path)
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    if path.suffix == ".csv":
        return pd.read_csv(path)
    raise ValueError(f"{path}: table must be .parquet or .csv")


def _columns(path: Path) -> set[str]:
    try:
        if path.suffix == ".parquet":
            return set(pq.read_schema(path).names)
        return set(pd.read_csv(path, nrows=0).columns)
    except Exception:  # noqa: BLE001 - an unreadable stray file is simply not one of our tables
        return set()


def load_episode_tables(folder: Path) -> pd.DataFrame:
    """Every ``episodes.parquet`` under ``folder``, concatenated, with the sub-folder in ``run``."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such directory")
    paths = sorted(folder.rglob(EPISODES_TABLE))
    if not paths:
        raise FileNotFoundError(f"{folder}: no {EPISODES_TABLE} found (run `simulate --out` first)")
    frames = []
    for path in paths:
        table = pd.read_parquet(path)
        missing = [c for c in REQUIRED_EPISODE_COLUMNS if c not in table.columns]
        if missing:
            raise ValueError(f"{path}: not an episodes table (lacks {', '.join(missing)})")
        frames.append(table.assign(run=str(path.parent.relative_to(folder))))
    return pd.concat(frames, ignore_index=True)


def load_branch_tables(folder: Path) -> pd.DataFrame:
    """Every ``branches.parquet`` (written by `branch`) under ``folder`` (empty when none)."""
    paths = sorted(Path(folder).rglob(BRANCHES_TABLE))
    frames = [pd.read_parquet(p) for p in paths]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def find_counterfactual_tables(folder: Path) -> list[Path]:
    """Parquet/csv files under ``folder`` whose columns make them counterfactual tables."""
    folder = Path(folder)
    found = []
    for path in sorted([*folder.rglob("*.parquet"), *folder.rglob("*.csv")]):
        if path.name not in (EPISODES_TABLE, BRANCHES_TABLE) and \
                set(REQUIRED_CF_COLUMNS) <= _columns(path):
            found.append(path)
    return found


def load_counterfactual_tables(folder: Path) -> pd.DataFrame:
    """All counterfactual tables under ``folder`` in one frame (empty when there are none)."""
    paths = find_counterfactual_tables(folder)
    frames = []
    for path in paths:
        table = read_table(path)
        if "episode" not in table.columns:
            table = table.assign(episode=path.stem)
        frames.append(table.assign(source=str(path.relative_to(folder))))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def load_step_timings(folder: Path, episodes: pd.DataFrame) -> pd.DataFrame:
    """Per-step stage timings read from each episode's MCAP (long form; see analyzers.timing).

    A recording that cannot be read is skipped with a warning naming it: the rest of a comparison
    stays useful, and a truncated recording still gives its complete steps.
    """
    from objcomp_replay.errors import RecordingError, TruncatedRecordingError
    from objcomp_replay.replay.reader import EpisodeReader

    folder = Path(folder)
    rows: list[dict[str, object]] = []
    for _, ep in episodes.iterrows():
        if not isinstance(ep.get("mcap"), str) or not ep["mcap"]:
            continue
        path = folder / str(ep.get("run", ".")) / ep["mcap"]
        records = []
        try:
            reader = EpisodeReader(path)
            for rec in reader.steps():
                records.append(rec)
        except TruncatedRecordingError as exc:
            warnings.warn(f"{path}: {exc}; using its {len(records)} complete step(s)", stacklevel=2)
        except (RecordingError, FileNotFoundError) as exc:
            warnings.warn(f"{path}: skipped for timings: {exc}", stacklevel=2)
            continue
        rows.extend(step_timing_rows(records, episode=str(ep["episode"]), method=str(ep["method"])))
    return pd.DataFrame(rows, columns=["episode", "method", "step", "stage", "seconds"])
