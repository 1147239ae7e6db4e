"""Replays over folders of recordings, one recording per job on an execution backend.

Every replay derives its seeds from the recording alone, so results do not depend on the worker,
the backend or the order. A recording that fails is reported by name with one line, and the
others still run (``objcomp_replay.execution``: retried once, then reported).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from objcomp_replay.errors import InputError
from objcomp_replay.execution import Backend, Job, JobResult, LocalBackend, run_jobs
from objcomp_replay.execution.jobs import STAGING_PREFIX


def episode_paths(target: str | Path) -> list[Path]:
    """A file as itself; a folder as every ``*.mcap`` under it (sorted, branches included), not
    counting the staging folders of batches still running (or killed) there."""
    target = Path(target)
    if target.is_dir():
        paths = sorted(p for p in target.rglob("*.mcap")
                       if not any(part.startswith(STAGING_PREFIX)
                                  for part in p.relative_to(target).parts))
        if not paths:
            raise InputError(f"{target}: no .mcap recordings in this folder")
        return paths
    if not target.exists():
        raise FileNotFoundError(f"{target}: no such file")
    return [target]


def _job(func: Callable[..., Any], item: Any, kwargs: dict[str, Any], out_dir: Path | None) -> Job:
    """A recording (a path) is an input file, shipped to workers that do not see it, given as
    ``path=``; any other item (a pair of paths, a (path, key) tuple) is passed as it is, as the
    first positional argument."""
    if isinstance(item, str | Path):
        return Job(name=Path(item).name, func=func, kwargs=kwargs, inputs={"path": Path(item)},
                   out_dir=out_dir)
    return Job(name=str(item), func=func, args=(item,), kwargs=kwargs, out_dir=out_dir)


def map_recordings(func: Callable[..., Any], paths: Sequence[Any], *, workers: int = 1,
                   backend: Backend | None = None, out_dir: Path | None = None,
                   progress: Callable[[int, int, Any, str], None] | None = None,
                   **kwargs: Any) -> list[tuple[Any, Any, str]]:
    """``func(path, **kwargs)`` for every path, in order; (path, result or None, error line).
    A recording is passed as ``path=`` (its parameter must be named so); other items positionally.

    Runs on ``backend`` (default: ``workers`` local processes). ``out_dir``: the function writes
    files there (it receives a staging folder as ``out_dir=``; the files land in ``out_dir``).
    ``progress(done, total, path, error)`` is called as each recording finishes.
    """
    jobs = [_job(func, p, kwargs, out_dir) for p in paths]
    done: list[int] = []

    def finished(i: int, res: JobResult) -> None:
        done.append(i)
        if progress is not None:
            progress(len(done), len(paths), paths[i], res.error)

    if backend is None:
        with LocalBackend(min(workers, max(len(paths), 1)) if workers >= 1 else workers) as local:
            results = run_jobs(local, jobs, unit="recording", on_result=finished)
    else:
        results = run_jobs(backend, jobs, unit="recording", on_result=finished)
    return [(p, r.value if r.ok else None, r.error) for p, r in zip(paths, results)]


def print_progress(what: str) -> Callable[[int, int, Any, str], None]:
    """A ``map_recordings`` progress callback printing one line per recording (stdout:
    stderr is kept for the one-line error of the CLI contract)."""
    def report(done: int, total: int, path: Any, error: str) -> None:
        name = " vs ".join(Path(p).name for p in path) if isinstance(path, tuple) else Path(path).name
        status = f"failed: {error}" if error else "done"
        print(f"{what} [{done}/{total}] {name}: {status}", flush=True)
    return report


def verify_many(paths: Sequence[Path], *, workers: int = 1, perception: bool = True,
                backend: Backend | None = None, exact: bool = False) -> list[tuple[Path, Any, str]]:
    from objcomp_replay.replay.verify import verify_episode

    return map_recordings(verify_episode, paths, workers=workers, backend=backend,
                          perception=perception, exact=exact)


def counterfactual_many(paths: Sequence[Path], methods: Sequence[str], *, workers: int = 1,
                        resample: dict[str, Any] | None = None, backend: Backend | None = None,
                        progress: Callable[[int, int, Any, str], None] | None = None,
                        pair_model: Path | None = None, reuse_executed: bool = False
                        ) -> tuple[pd.DataFrame, list[tuple[Path, Any, str]]]:
    """One table over many recordings (rows keep their ``episode``), and each recording's result
    (``reuse_executed``: ``counterfactual.step_rows``)."""
    from objcomp_replay.replay.counterfactual import counterfactual_episode

    results = map_recordings(counterfactual_episode, paths, workers=workers, backend=backend,
                             progress=progress,
                             methods=list(methods), resample=resample, pair_model=pair_model,
                             reuse_executed=reuse_executed)
    tables = [r.table for _, r, _ in results if r is not None and not r.table.empty]
    table = pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()
    return table, results


