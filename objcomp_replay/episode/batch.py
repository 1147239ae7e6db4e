"""Many episodes in parallel worker processes, collected into one episodes table.

Each episode builds its own simulator and derives every seed from its config, so the result of an
episode does not depend on which worker ran it or in which order: a batch with 1 worker and with 4
workers gives the same table (timings aside).

The table is an index of the folder's recordings (objcomp_replay/episodes_table.py): a worker
writes each finished episode's row beside its recording atomically, and the batch merges it into
``episodes.parquet`` under the folder's lock as soon as it arrives, so another run into the same
folder keeps its rows, and a batch that is killed keeps the rows of the episodes it finished.
"""

from __future__ import annotations

import multiprocessing
import sys
import traceback
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from objcomp_replay.episodes_table import EPISODES_TABLE, merge_rows, read_table, write_row
from objcomp_replay.types import EpisodeConfig

__all__ = ["EPISODES_TABLE", "BatchResult", "run_batch", "summarise", "mean_ci"]


@dataclass
class BatchResult:
    table: pd.DataFrame  # one row per finished episode, sorted by episode name
    errors: list[tuple[str, str]]  # (episode name, one-line reason) of episodes that failed


def _run_one(config: EpisodeConfig, out_dir: str, rrd: bool) -> tuple[str, dict | None, str]:
    """Worker entry point: never raises, so one broken episode cannot take the batch down."""
    from objcomp_replay.episode.runner import episode_name, run_episode

    name = episode_name(config)
    try:
        row = {**run_episode(config, Path(out_dir), rrd=rrd).row(), "complete": True,
               "problems": ""}
        write_row(Path(out_dir), row)  # the episode has ended: its row is safe on disk now
        return name, row, ""
    except Exception as exc:  # noqa: BLE001 - reported per episode, the batch goes on
        detail = traceback.format_exception_only(type(exc), exc)[-1].strip()
        return name, None, detail


def run_batch(configs: Sequence[EpisodeConfig], out_dir: Path, *, workers: int = 1,
              rrd: bool = True, progress: bool = True) -> BatchResult:
    """Run every config, in ``workers`` processes, merging each finished episode's row into
    ``out_dir/episodes.parquet`` (the returned table holds this batch's rows only)."""
    out_dir = Path(out_dir)
    read_table(out_dir / EPISODES_TABLE)  # a damaged table is refused before any work
    out_dir.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    errors: list[tuple[str, str]] = []
    bar = _progress(len(configs), progress)
    if workers <= 1:
        outcomes = (_run_one(c, str(out_dir), rrd) for c in configs)
        for name, row, err in outcomes:
            _collect(out_dir, name, row, err, rows, errors, bar)
    else:
        ctx = multiprocessing.get_context("spawn")  # no inherited pybullet/open3d/numba state
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = [pool.submit(_run_one, c, str(out_dir), rrd) for c in configs]
            for fut in as_completed(futures):
                _collect(out_dir, *fut.result(), rows, errors, bar)
    if bar is not None:
        bar.close()
    table = pd.DataFrame(rows)
    if not table.empty:
        table = table.sort_values("episode", kind="stable").reset_index(drop=True)
    return BatchResult(table=table, errors=sorted(errors))


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, desc="episodes", unit="episode", file=sys.stderr, dynamic_ncols=True)


def _collect(out_dir: Path, name: str, row: dict | None, err: str, rows: list, errors: list,
             bar) -> None:
    if row is not None:
        rows.append(row)
        merge_rows(out_dir, [row])
    else:
        errors.append((name, err))
    if bar is not None:
        bar.update(1)
        bar.set_postfix_str(f"last finished: {name}")  # tqdm trims the line end, not its start


def mean_ci(values: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """Mean and the two-sided Student-t confidence interval (the paper's error bars)."""
    values = np.asarray(values, dtype=np.float64)
    mean = float(values.mean()) if values.size else float("nan")
    if values.size < 2:
        return mean, float("nan"), float("nan")
    half = float(stats.sem(values) * stats.t.ppf(0.5 + level / 2, values.size - 1))
    return mean, mean - half, mean + half


def summarise(table: pd.DataFrame) -> pd.DataFrame:
    """Per task and method: episodes, mean reward with 95% CI, steps, grasp success rate, time."""
    if table.empty:
        return pd.DataFrame()
    rows = []
    time_cols = [c for c in table.columns if c.startswith("time_") and c != "time_build_s"]
    for (task, method), grp in table.groupby(["task", "method"], sort=True):
        mean, lo, hi = mean_ci(grp["reward"].to_numpy())
        grasps = grp["successes"].sum() + grp["failures"].sum()
        rows.append({
            "task": task, "method": method, "episodes": len(grp), "reward_mean": mean,
            "reward_ci_low": lo, "reward_ci_high": hi, "steps_mean": grp["steps"].mean(),
            "grasp_success_rate": grp["successes"].sum() / grasps if grasps else float("nan"),
            "step_time_s": grp[time_cols].sum(axis=1).mean() if time_cols else float("nan"),
        })
    return pd.DataFrame(rows)
