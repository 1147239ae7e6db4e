"""What a long-lived worker loads once, before its first job, instead of once per episode.

Importing the simulator (pybullet), perception (open3d, OpenCV), the recorders (mcap, rerun) and
the belief and planner (numba) costs seconds, and parsing the pair models tens of milliseconds;
both are paid here, once per worker process. The numba kernels are compiled (or loaded from their
disk cache) on the worker's first episode and stay compiled in the process for every later one,
which is why workers are long-lived (pool processes, Ray actors) rather than one per job.
"""

from __future__ import annotations

import importlib
import time

WARM_MODULES = ("objcomp_replay.episode.runner", "objcomp_replay.episode.batch",
                "objcomp_replay.replay.verify", "objcomp_replay.replay.counterfactual",
                "objcomp_replay.replay.branch", "objcomp_replay.perception.pipeline",
                "recorders")


def warm_worker() -> float:
    """Import the heavy modules and load the default pair models; seconds it took."""
    t0 = time.perf_counter()
    for name in WARM_MODULES:
        importlib.import_module(name)
    from objcomp_replay.perception.config import DEFAULT_PAIR_MODEL, DEFAULT_REAL_PAIR_MODEL
    from objcomp_replay.perception.pipeline import get_pair_model

    for path in (DEFAULT_PAIR_MODEL, DEFAULT_REAL_PAIR_MODEL):
        if path.is_file():
            get_pair_model(path)
    return time.perf_counter() - t0
