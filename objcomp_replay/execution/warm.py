"""What a long-lived worker loads once, before its first job, instead of once per episode.

Importing the simulator (pybullet), perception (open3d, OpenCV), the recorders (mcap, rerun) and
the belief and planner (numba) costs seconds, and parsing the pair models tens of milliseconds;
both are paid here, once per worker process. The numba kernels are compiled (or loaded from their
disk cache) on the worker's first episode and stay compiled in the process for every later one,
which is why workers are long-lived (pool processes, Ray actors) rather than one per job.

One thread per worker. A backend runs one worker per core, so a worker's BLAS or OpenCV thread
pool would only oversubscribe the cores. Ray already sets ``OMP_NUM_THREADS=1`` in its workers
(OpenBLAS follows it; OpenCV does not); the local pool's spawned processes inherit the driver's
environment. ``limit_threads`` gives both the same configuration, so the two backends run the
same arithmetic on the same number of threads and their throughputs compare like with like.
(The results do not depend on it: the tests compare a threaded driver with single-threaded
workers, bit for bit.)
"""

from __future__ import annotations

import importlib
import time

WARM_MODULES = ("objcomp_replay.sim.runner", "objcomp_replay.sim.batch",
                "objcomp_replay.replay.verify", "objcomp_replay.replay.counterfactual",
                "objcomp_replay.sim.branch", "objcomp_replay.perception.pipeline",
                "recorders")


WORKER_THREADS = 1


def limit_threads(n: int = WORKER_THREADS) -> dict[str, int]:
    """Cap this process's BLAS/OpenMP pools and OpenCV's pool at ``n`` threads; what was set."""
    import cv2
    from threadpoolctl import threadpool_info, threadpool_limits

    threadpool_limits(n)
    cv2.setNumThreads(n)
    pools = {i["internal_api"]: int(i["num_threads"]) for i in threadpool_info()}
    return {**pools, "opencv": int(cv2.getNumThreads())}


def warm_worker(threads: int | None = WORKER_THREADS) -> float:
    """Limit threads (None: leave them), import the heavy modules, load the default pair models;
    the seconds it took."""
    t0 = time.perf_counter()
    if threads is not None:
        limit_threads(threads)
    for name in WARM_MODULES:
        importlib.import_module(name)
    from objcomp_replay.perception.config import DEFAULT_PAIR_MODEL, DEFAULT_REAL_PAIR_MODEL
    from objcomp_replay.perception.pipeline import get_pair_model

    for path in (DEFAULT_PAIR_MODEL, DEFAULT_REAL_PAIR_MODEL):
        if path.is_file():
            get_pair_model(path)
    return time.perf_counter() - t0
