"""The local backend: the driver process itself (1 worker) or a pool of spawned processes.

Processes are spawned, not forked, so no pybullet/open3d/numba state is inherited; the pool lives
as long as the backend, so a second batch on the same backend (and every episode after a worker's
first) reuses warm workers. Pool workers always see the driver's files, so jobs write in place
(through staging folders and atomic renames) and nothing is shipped as bytes.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool

from objcomp_replay.errors import InputError
from objcomp_replay.execution.jobs import Job, JobResult, execute
from objcomp_replay.execution.warm import WORKER_THREADS, warm_worker


def _execute_shared(job: Job) -> JobResult:
    return execute(job, shared=True)


def _init_worker(threads: int | None) -> None:
    warm_worker(threads)


class LocalBackend:
    """``workers`` = 1 runs jobs in this process, in order; more runs them in a process pool.

    ``processes=True`` uses a pool even for one worker (a fresh process, as a benchmark of
    start-up needs); a job that kills its process then loses a worker, not the driver.
    ``threads``: BLAS/OpenCV threads per pool process (``warm.WORKER_THREADS``; None leaves the
    libraries' defaults, for measuring the choice). The driver process itself is left alone.
    """

    name = "local"

    def __init__(self, workers: int = 1, *, processes: bool | None = None,
                 threads: int | None = WORKER_THREADS) -> None:
        if workers < 1:
            raise InputError(f"--workers must be at least 1, got {workers}")
        self.workers = workers
        self.processes = workers > 1 if processes is None else processes
        self.threads = threads
        self._pool: ProcessPoolExecutor | None = None

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            ctx = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                             initializer=_init_worker,
                                             initargs=(self.threads,))
        return self._pool

    def run(self, jobs: Sequence[Job]) -> Iterator[tuple[int, JobResult]]:
        if not self.processes:
            for i, job in enumerate(jobs):
                yield i, execute(job, shared=True)
            return
        pool = self._get_pool()
        futures: dict[Future[JobResult], int] = {pool.submit(_execute_shared, j): i
                                                 for i, j in enumerate(jobs)}
        broken = False
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                yield i, fut.result()
            except BrokenProcessPool as exc:  # a worker died: every unfinished job is lost
                broken = True
                yield i, JobResult(name=jobs[i].name, error=f"lost worker ({exc})")
        if broken:  # the next run (the retry) starts a fresh pool
            self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __enter__(self) -> LocalBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
