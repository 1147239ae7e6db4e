"""The Backend protocol and the driver loop every batch shares: progress, one retry, reports.

A backend only says *where* jobs run. ``run_jobs`` owns what is the same everywhere: the progress
bar on the driver, writing the files that came home, and the failure rule — a job that raised or
whose worker was lost is reported by name in one line (stdout) and run once more after the
others; a job that fails twice is returned with its error, and the rest of the batch goes on.
Bad input (an ``ObjcompError``: a damaged recording, an unknown option) is not retried: the same
input fails the same way, and the command reports it once.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Protocol

from objcomp_replay.execution.jobs import Job, JobResult, bring_home

RETRIES = 1  # the rule: a failed job or lost worker is retried once


class Backend(Protocol):
    """Runs jobs somewhere; yields ``(index into jobs, result)`` as each one finishes.

    A lost worker is a result with ``error`` starting with ``lost worker``; the backend replaces
    the worker itself. Backends are context managers: ``close`` ends what they started.
    """

    name: str
    workers: int

    def run(self, jobs: Sequence[Job]) -> Iterator[tuple[int, JobResult]]: ...

    def close(self) -> None: ...

    def __enter__(self) -> Backend: ...

    def __exit__(self, *exc: object) -> None: ...


def run_jobs(backend: Backend, jobs: Sequence[Job], *, progress: bool = False,
             unit: str = "job", report: Callable[[str], None] | None = None,
             on_result: Callable[[int, JobResult], None] | None = None) -> list[JobResult]:
    """Every job's final result, in the order of ``jobs``.

    ``report`` receives the one-line retry notices (default: stdout, since stderr carries the
    CLI's one-line error); ``on_result(index, result)`` is called as each job's final result
    arrives (completion order), for callers that show their own progress.
    """
    say = report or (lambda line: print(line, flush=True))
    results: list[JobResult | None] = [None] * len(jobs)
    bar = _progress(len(jobs), unit, progress)
    pending = list(range(len(jobs)))
    for attempt in range(RETRIES + 1):
        if not pending:
            break
        failed: list[int] = []
        for k, res in backend.run([jobs[i] for i in pending]):
            i = pending[k]
            res.attempts = attempt + 1
            bring_home(jobs[i], res)
            results[i] = res
            if res.ok or not res.retry or attempt == RETRIES:
                if on_result is not None:
                    on_result(i, res)
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix_str(f"last finished: {jobs[i].name}")  # trims the end, not the start
            else:
                failed.append(i)
                say(f"objcomp-replay: {unit} {jobs[i].name} failed on {res.worker or backend.name}"
                    f" ({res.error}); retrying once")
        pending = sorted(failed)
    if bar is not None:
        bar.close()
    return [r for r in results if r is not None]


def _progress(total: int, unit: str, enabled: bool):  # noqa: ANN202 - tqdm or None
    if not enabled or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, file=sys.stderr, dynamic_ncols=True)
