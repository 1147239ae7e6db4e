"""A folder's episodes table, ``DIR/episodes.parquet``, kept as an index of the recordings there.

Nothing is lost when runs overlap or die:

* each finished episode's row is written next to its recording as ``<episode>.row.json``, in one
  atomic step (temporary file, fsync, rename), the moment the episode ends;
* the table is rebuilt from the table on disk plus every row file of the folder whose recording
  still exists, under an exclusive lock on ``DIR/.episodes.lock`` (``fcntl.flock``), and replaced
  atomically; so two runs into one folder (concurrent or one after the other) keep every row, and
  a run killed after some episodes leaves their rows (in the table, or at worst in row files the
  next merge picks up);
* ``objcomp-replay index DIR`` (objcomp_replay.replay.index) rebuilds the table from the
  recordings alone.

Rows are keyed by ``episode``: a later row of the same episode replaces the earlier one (re-running
an episode or a branch). This module imports no simulator, so bag imports and replays use it too.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
from collections.abc import Iterable, Iterator
from pathlib import Path

import pandas as pd

from objcomp_replay.errors import InputError

EPISODES_TABLE = "episodes.parquet"
ROW_SUFFIX = ".row.json"
LOCK_FILE = ".episodes.lock"


def _atomic_write(path: Path, write) -> None:
    """``write(tmp_path)``, fsync, rename over ``path``: readers see old or new, never half."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        write(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_row(folder: Path, row: dict[str, object]) -> Path:
    """The episode's row beside its recording, atomically: ``folder/<episode>.row.json``."""
    path = Path(folder) / f"{row['episode']}{ROW_SUFFIX}"

    def write(tmp: Path) -> None:
        tmp.write_text(json.dumps(row, sort_keys=True, default=_json_default))

    _atomic_write(path, write)
    return path


def _json_default(value: object) -> object:
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    raise TypeError(f"cannot store {type(value).__name__} in an episode row")


@contextlib.contextmanager
def locked(folder: Path) -> Iterator[None]:
    """Hold the folder's table lock (blocking; released when the process dies, too)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / LOCK_FILE, "a+b") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def read_table(path: Path) -> pd.DataFrame:
    """An episodes table on disk (empty if absent); a damaged one is an InputError naming it."""
    path = Path(path)
    if not path.exists():
        return pd.DataFrame()
    try:
        return pd.read_parquet(path)
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        raise InputError(f"{path} is not a readable episodes table ({exc}); rebuild it from the "
                         f"recordings with `objcomp-replay index {path.parent}`") from None


def row_files(folder: Path) -> list[dict[str, object]]:
    """Rows written beside recordings that still exist (a deleted recording drops its row)."""
    rows = []
    for path in sorted(Path(folder).glob(f"*{ROW_SUFFIX}")):
        try:
            row = json.loads(path.read_text())
        except (OSError, ValueError):
            continue  # never half-written (atomic); unreadable means foreign: not ours to use
        mcap = row.get("mcap")
        if isinstance(mcap, str) and (Path(folder) / mcap).exists():
            rows.append(row)
    return rows


def _combine(old: pd.DataFrame, new: pd.DataFrame) -> pd.DataFrame:
    if new.empty:
        return old
    if not old.empty and "episode" in old.columns:
        old = old[~old["episode"].isin(new["episode"])]
    both = pd.concat([old, new], ignore_index=True) if not old.empty else new
    return both.sort_values("episode", kind="stable").reset_index(drop=True)


def merge_table(path: Path, rows: pd.DataFrame | Iterable[dict[str, object]], *,
                with_row_files: bool = False) -> pd.DataFrame:
    """Add ``rows`` to the table at ``path`` under the folder's lock (rows of the same episode
    replace the older ones); with ``with_row_files`` also every row file of the folder. Returns
    the table written."""
    path = Path(path)
    new = rows if isinstance(rows, pd.DataFrame) else pd.DataFrame(list(rows))
    with locked(path.parent):
        table = read_table(path)
        if with_row_files:
            table = _combine(table, pd.DataFrame(row_files(path.parent)))
        table = _combine(table, new)
        if not table.empty:
            _atomic_write(path, lambda tmp: table.to_parquet(tmp, index=False))
    return table


def merge_rows(folder: Path, rows: Iterable[dict[str, object]] = ()) -> pd.DataFrame:
    """``folder/episodes.parquet`` merged with every row file there and ``rows``."""
    return merge_table(Path(folder) / EPISODES_TABLE, rows, with_row_files=True)


def replace_table(folder: Path, table: pd.DataFrame) -> Path:
    """Write ``table`` as the folder's episodes table (under the lock), replacing what was there."""
    path = Path(folder) / EPISODES_TABLE
    table = table.sort_values("episode", kind="stable").reset_index(drop=True)
    with locked(path.parent):
        _atomic_write(path, lambda tmp: table.to_parquet(tmp, index=False))
    return path
