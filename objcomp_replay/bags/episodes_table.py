"""The imported session's row in its folder's episodes table, so ``compare DIR`` includes it.

``compare`` finds episodes through ``episodes.parquet`` files (what ``simulate`` writes); an
imported real session gets a row of the same columns there. Importing the same episode again
replaces its row instead of adding a duplicate.
"""

from __future__ import annotations

from pathlib import Path

from objcomp_replay.episodes_table import EPISODES_TABLE, merge_rows

__all__ = ["EPISODES_TABLE", "episode_row", "update_episodes_table"]


def episode_row(name: str, config: object, *, reward: float, steps: int, successes: int,
                failures: int, mcap: Path, rrd: Path | None, timings: dict[str, float],
                ) -> dict[str, object]:
    """A row with the columns of a simulated episode (``EpisodeResult.row``)."""
    row: dict[str, object] = {
        "episode": name, "task": config.task, "method": config.method, "suite": config.suite,
        "scene": config.scene_index, "seed": config.seed, "reward": float(reward),
        "steps": int(steps), "successes": int(successes), "failures": int(failures),
        "multi_lifts": 0, "stop_reason": "end of recording", "mcap": mcap.name,
        "rrd": rrd.name if rrd is not None and rrd.parent.resolve() == mcap.parent.resolve()
        else ""}
    for stage, total in sorted(timings.items()):
        row[f"time_{stage}_s"] = total / max(steps, 1)
    return row


def update_episodes_table(folder: Path, row: dict[str, object]) -> Path:
    """Add (or replace, by episode name) the row in ``folder/episodes.parquet`` (under the
    folder's lock, atomically: objcomp_replay/episodes_table.py)."""
    merge_rows(folder, [row])
    return Path(folder) / EPISODES_TABLE
