"""Replays over folders of recordings, one recording per worker process.

Every replay derives its seeds from the recording alone, so results do not depend on the worker
or the order; processes are spawned (not forked) so no pybullet/open3d/numba state is inherited.
A recording that fails is reported by name with one line, and the others still run.
"""

from __future__ import annotations

import multiprocessing
import traceback
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import pandas as pd

from objcomp_replay.errors import InputError


def episode_paths(target: str | Path) -> list[Path]:
    """A file as itself; a folder as every ``*.mcap`` under it (sorted, branches included)."""
    target = Path(target)
    if target.is_dir():
        paths = sorted(target.rglob("*.mcap"))
        if not paths:
            raise InputError(f"{target}: no .mcap recordings in this folder")
        return paths
    if not target.exists():
        raise FileNotFoundError(f"{target}: no such file")
    return [target]


def _one_line(exc: BaseException) -> str:
    return traceback.format_exception_only(type(exc), exc)[-1].strip()


def _guarded(func: Callable[..., Any], path: Path, kwargs: dict[str, Any]) -> tuple[Path, Any, str]:
    """Worker entry: never raises, so one broken recording cannot stop the others."""
    try:
        return path, func(path, **kwargs), ""
    except Exception as exc:  # noqa: BLE001 - reported per recording
        return path, None, _one_line(exc)


def map_recordings(func: Callable[..., Any], paths: Sequence[Path], *, workers: int = 1,
                   **kwargs: Any) -> list[tuple[Path, Any, str]]:
    """``func(path, **kwargs)`` for every path, in order; (path, result or None, error line)."""
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    if workers == 1 or len(paths) <= 1:
        return [_guarded(func, p, kwargs) for p in paths]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(paths)), mp_context=ctx) as pool:
        futures = [pool.submit(_guarded, func, p, kwargs) for p in paths]
        return [f.result() for f in futures]


def verify_many(paths: Sequence[Path], *, workers: int = 1, perception: bool = True
                ) -> list[tuple[Path, Any, str]]:
    from objcomp_replay.replay.verify import verify_episode

    return map_recordings(verify_episode, paths, workers=workers, perception=perception)


def counterfactual_many(paths: Sequence[Path], methods: Sequence[str], *, workers: int = 1,
                        resample: dict[str, Any] | None = None) -> tuple[pd.DataFrame, list[tuple[Path, Any, str]]]:
    """One table over many recordings (rows keep their ``episode``), and each recording's result."""
    from objcomp_replay.replay.counterfactual import counterfactual_episode

    results = map_recordings(counterfactual_episode, paths, workers=workers,
                             methods=list(methods), resample=resample)
    tables = [r.table for _, r, _ in results if r is not None and not r.table.empty]
    table = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    return table, results


def branch_many(paths: Iterable[Path], at_step: int, method: str, out_dir: Path, *,
                runs: int = 1, workers: int = 1, rrd: bool = False
                ) -> tuple[pd.DataFrame, list[tuple[Path, Any, str]]]:
    """Branch every recording at the same step; the tables are merged in the calling process.

    Workers write the branch recordings only; the shared tables are written once here, so no
    two processes ever write the same file.
    """
    from objcomp_replay.replay.branch import (BRANCHES_TABLE, EPISODES_TABLE, merge_table)

    results = map_recordings(_branch_no_tables, list(paths), workers=workers, at_step=at_step,
                             method=method, out_dir=str(out_dir), runs=runs, rrd=rrd)
    tables = [t for _, t, _ in results if t is not None]
    table = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    if not table.empty:
        merge_table(Path(out_dir) / BRANCHES_TABLE, table)
        merge_table(Path(out_dir) / EPISODES_TABLE, table)
    return table, results


def _branch_no_tables(path: Path, *, at_step: int, method: str, out_dir: str, runs: int,
                      rrd: bool) -> pd.DataFrame:
    from objcomp_replay.replay.branch import branch_episode

    return branch_episode(path, at_step, method, Path(out_dir), runs=runs, rrd=rrd,
                          write_tables=False)
