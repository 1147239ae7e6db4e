"""Replays over folders of recordings, one recording per worker process.

Every replay derives its seeds from the recording alone, so results do not depend on the worker
or the order; processes are spawned (not forked) so no pybullet/open3d/numba state is inherited.
A recording that fails is reported by name with one line, and the others still run.
"""

from __future__ import annotations

import multiprocessing
import traceback
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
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


def map_recordings(func: Callable[..., Any], paths: Sequence[Any], *, workers: int = 1,
                   progress: Callable[[int, int, Any, str], None] | None = None,
                   **kwargs: Any) -> list[tuple[Any, Any, str]]:
    """``func(path, **kwargs)`` for every path, in order; (path, result or None, error line).

    ``progress(done, total, path, error)`` is called as each recording finishes (in completion
    order), so a long batch shows it is alive.
    """
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    out: list[tuple[Any, Any, str] | None] = [None] * len(paths)

    def finished(i: int, item: tuple[Any, Any, str]) -> None:
        out[i] = item
        if progress is not None:
            progress(sum(o is not None for o in out), len(paths), item[0], item[2])

    if workers == 1 or len(paths) <= 1:
        for i, p in enumerate(paths):
            finished(i, _guarded(func, p, kwargs))
        return out  # type: ignore[return-value]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(paths)), mp_context=ctx) as pool:
        futures = {pool.submit(_guarded, func, p, kwargs): i for i, p in enumerate(paths)}
        for fut in as_completed(futures):
            finished(futures[fut], fut.result())
    return out  # type: ignore[return-value]


def print_progress(what: str) -> Callable[[int, int, Any, str], None]:
    """A ``map_recordings`` progress callback printing one line per recording (stdout:
    stderr is kept for the one-line error of the CLI contract)."""
    def report(done: int, total: int, path: Any, error: str) -> None:
        name = " vs ".join(Path(p).name for p in path) if isinstance(path, tuple) else Path(path).name
        status = f"failed: {error}" if error else "done"
        print(f"{what} [{done}/{total}] {name}: {status}", flush=True)
    return report


def verify_many(paths: Sequence[Path], *, workers: int = 1, perception: bool = True
                ) -> list[tuple[Path, Any, str]]:
    from objcomp_replay.replay.verify import verify_episode

    return map_recordings(verify_episode, paths, workers=workers, perception=perception)


def counterfactual_many(paths: Sequence[Path], methods: Sequence[str], *, workers: int = 1,
                        resample: dict[str, Any] | None = None,
                        progress: Callable[[int, int, Any, str], None] | None = None
                        ) -> tuple[pd.DataFrame, list[tuple[Path, Any, str]]]:
    """One table over many recordings (rows keep their ``episode``), and each recording's result."""
    from objcomp_replay.replay.counterfactual import counterfactual_episode

    results = map_recordings(counterfactual_episode, paths, workers=workers, progress=progress,
                             methods=list(methods), resample=resample)
    tables = [r.table for _, r, _ in results if r is not None and not r.table.empty]
    table = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    return table, results


def branch_many(paths: Iterable[Path], at_step: int, method: str, out_dir: Path, *,
                runs: int = 1, workers: int = 1, rrd: bool = False,
                progress: Callable[[int, int, Any, str], None] | None = None
                ) -> tuple[pd.DataFrame, list[tuple[Path, Any, str]]]:
    """Branch every recording at the same step; the tables are merged in the calling process.

    Workers write the branch recordings only; the shared tables are written once here, so no
    two processes ever write the same file.
    """
    from objcomp_replay.replay.branch import BRANCHES_TABLE, EPISODES_TABLE, merge_table

    results = map_recordings(_branch_no_tables, list(paths), workers=workers, progress=progress,
                             at_step=at_step,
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
