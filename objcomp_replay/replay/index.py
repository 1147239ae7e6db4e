"""Rebuild a folder's episodes table from its recordings alone (`objcomp-replay index DIR`).

The recordings are the record of truth; the table is an index of them. When the table is lost or
stale (a run killed before it merged its rows, files copied between folders), every ``*.mcap`` of
the folder gives its row again: config, reward and grasp counts from the complete steps' decisions
and outcomes, stop reason and stage timings from the episode summary. A recording that did not
reach its end (cut off, corrupt, interrupted) gets ``complete = False`` and its ``problems``, so
``compare`` leaves it out and says so; a file that is not a readable episode gets no row and is
reported.

A batch writes each episode in a staging folder (``DIR/.incoming-*``, objcomp_replay.execution)
and moves it into ``DIR`` when the episode ends, so an episode whose batch was killed is left
there: it is indexed too, flagged incomplete, under its staging path (while a batch is still
running, its episodes in progress are flagged the same way).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from objcomp_replay.episode_rows import Tally, episode_row
from objcomp_replay.episodes_table import replace_table
from objcomp_replay.errors import RecordingError
from objcomp_replay.execution.jobs import STAGING_PREFIX


@dataclass
class IndexResult:
    table: pd.DataFrame  # one row per readable recording, sorted by episode
    path: Path | None  # the table written (None when no recording was readable)
    unreadable: list[str] = field(default_factory=list)  # "name: reason" per skipped file

    @property
    def incomplete(self) -> pd.DataFrame:
        return self.table[~self.table["complete"]] if not self.table.empty else self.table


def recording_row(path: Path) -> dict[str, object]:
    """The episodes-table row of one recording (RecordingError if it is not a readable episode)."""
    from objcomp_replay.replay.reader import EpisodeReader

    reader = EpisodeReader(path)
    tally = Tally()
    for s in reader.step_summaries():
        tally.add(s.outcome, s.reward)
    summary = reader.summary or {}
    complete = not reader.truncated
    timings = summary.get("timings") if complete else None
    rrd = path.with_suffix(".rrd")
    return episode_row(
        path.stem, reader.config, tally,
        stop_reason=str(summary.get("stop_reason", "")) if complete else "incomplete",
        mcap=path.name, rrd=rrd.name if rrd.exists() else "",
        timings={str(k): float(v) for k, v in timings.items()} if isinstance(timings, dict)
        else None, complete=complete, problems=reader.cut_reason)


def index_folder(folder: Path) -> IndexResult:
    """Read every ``folder/*.mcap`` and replace ``folder/episodes.parquet`` with their rows."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"{folder} is a file; give the folder of the recordings")
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such directory")
    rows, unreadable = [], []
    for path in sorted(folder.glob("*.mcap")):
        try:
            rows.append(recording_row(path))
        except (RecordingError, OSError) as exc:
            unreadable.append(f"{path.name}: {exc}")
    placed = {str(r["episode"]) for r in rows}
    for path in sorted(folder.glob(f"{STAGING_PREFIX}*/*.mcap")):
        if path.stem in placed:  # a later run finished the same episode
            continue
        rel = path.relative_to(folder)
        try:
            row = recording_row(path)
        except (RecordingError, OSError) as exc:
            unreadable.append(f"{rel}: {exc}")
            continue
        reason = f"left in {rel.parent} by a batch that did not finish it"
        row.update(mcap=str(rel), complete=False, stop_reason="incomplete",
                   problems=f"{reason}; {row['problems']}" if row["problems"] else reason)
        rows.append(row)
    if not rows:
        if unreadable:
            raise RecordingError(f"{folder}: no readable episode recording; {unreadable[0]}")
        raise RecordingError(f"{folder}: no .mcap recordings in this folder")
    table = pd.DataFrame(rows).sort_values("episode", kind="stable").reset_index(drop=True)
    return IndexResult(table=table, path=replace_table(folder, table), unreadable=unreadable)
