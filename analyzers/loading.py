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
from objcomp_replay.errors import InputError
from objcomp_replay.replay.query import step_timing_rows

EPISODES_TABLE = "episodes.parquet"
BRANCHES_TABLE = "branches.parquet"


def read_table(path: Path) -> pd.DataFrame:
    """A parquet or csv table, by suffix."""
    path = Path(path)
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    if path.suffix == ".csv":
        return pd.read_csv(path)
    raise InputError(f"{path}: table must be .parquet or .csv")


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
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"{folder} is a file; give the folder holding {EPISODES_TABLE}")
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such directory")
    paths = sorted(folder.rglob(EPISODES_TABLE))
    if not paths:
        raise FileNotFoundError(f"{folder}: no {EPISODES_TABLE} found (run `simulate --out` first)")
    frames = []
    for path in paths:
        table = _read_parquet(path)
        missing = [c for c in REQUIRED_EPISODE_COLUMNS if c not in table.columns]
        if missing:
            raise InputError(f"{path}: not an episodes table (lacks {', '.join(missing)})")
        frames.append(table.assign(run=str(path.parent.relative_to(folder))))
    return pd.concat(frames, ignore_index=True)


def _read_parquet(path: Path) -> pd.DataFrame:
    """A parquet table; a damaged or foreign file is an InputError naming it."""
    try:
        return pd.read_parquet(path)
    except (OSError, ValueError) as exc:  # pyarrow: ArrowInvalid (a ValueError), ArrowIOError
        if isinstance(exc, (FileNotFoundError, PermissionError, IsADirectoryError)):
            raise
        raise InputError(f"{path}: not a readable parquet table ({exc})") from None


def incomplete_episodes(episodes: pd.DataFrame) -> pd.DataFrame:
    """Rows that `objcomp-replay index` flagged as incomplete (``complete`` False)."""
    if "complete" not in episodes.columns:
        return episodes.iloc[0:0]
    return episodes[~episodes["complete"].fillna(True).astype(bool)]


def load_branch_tables(folder: Path) -> pd.DataFrame:
    """Every ``branches.parquet`` (written by `branch`) under ``folder`` (empty when none)."""
    paths = sorted(Path(folder).rglob(BRANCHES_TABLE))
    frames = [_read_parquet(p) for p in paths]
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


def load_step_timings(folder: Path, episodes: pd.DataFrame,
                      skipped: list[str] | None = None) -> pd.DataFrame:
    """Per-step stage timings read from each episode's MCAP (long form; see analyzers.timing).

    Only whole recordings count: one that is missing, unreadable, damaged (a step lost, cut off,
    corrupt) or interrupted is left out entirely, since its partial timings would bias the means
    towards the steps that happened to survive. Each one left out is named in a warning and
    appended to ``skipped`` (the CLI turns a non-empty list into exit 2).
    """
    from objcomp_replay.errors import RecordingError
    from objcomp_replay.replay.reader import EpisodeReader

    folder = Path(folder)
    rows: list[dict[str, object]] = []

    def skip(text: str) -> None:
        warnings.warn(text, stacklevel=3)
        if skipped is not None:
            skipped.append(text)

    for _, ep in episodes.iterrows():
        if not isinstance(ep.get("mcap"), str) or not ep["mcap"]:
            continue
        path = folder / str(ep.get("run", ".")) / ep["mcap"]
        try:
            reader = EpisodeReader(path)
            records = list(reader.steps())
        except (RecordingError, FileNotFoundError) as exc:
            skip(f"{path}: left out of the timings: {exc}")
            continue
        if reader.truncated:
            skip(f"{path}: left out of the timings: {reader.cut_reason}")
            continue
        rows.extend(step_timing_rows(records, episode=str(ep["episode"]), method=str(ep["method"])))
    return pd.DataFrame(rows, columns=["episode", "method", "step", "stage", "seconds"])
