"""The imported session's row in its folder's episodes table, so ``compare DIR`` includes it.

``compare`` finds episodes through ``episodes.parquet`` files (what ``simulate`` writes); an
imported real session gets a row of the same columns there. Importing the same episode again
replaces its row instead of adding a duplicate.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

#: The name ``simulate`` (episode.batch) and ``compare`` (analyzers.loading) use; not imported
#: from there because that would pull pybullet into every bag read.
EPISODES_TABLE = "episodes.parquet"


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
    """Add (or replace, by episode name) the row in ``folder/episodes.parquet``."""
    path = Path(folder) / EPISODES_TABLE
    new = pd.DataFrame([row])
    if path.is_file():
        old = pd.read_parquet(path)
        if "episode" in old.columns:
            old = old[old["episode"] != row["episode"]]
        new = pd.concat([old, new], ignore_index=True)
    new = new.sort_values("episode", kind="stable").reset_index(drop=True)
    tmp = path.with_name(path.name + ".partial")
    new.to_parquet(tmp, index=False)
    tmp.replace(path)
    return path
