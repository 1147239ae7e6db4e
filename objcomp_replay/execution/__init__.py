"""Where batches run: the execution layer behind simulate, branch, counterfactual and verify.

The batch code says *what* runs (a list of ``Job``s: episode configs, recordings and a function);
a backend says *where* (``LocalBackend``: this process or a local process pool; ``RayBackend``:
long-lived actors on a Ray cluster); ``run_jobs`` is the driver loop they share (progress, files
coming home, one retry per failed job). Ray is imported only when its backend is asked for.
"""

from objcomp_replay.execution.base import Backend, run_jobs
from objcomp_replay.execution.jobs import Job, JobResult, replace_atomic
from objcomp_replay.execution.local import LocalBackend
from objcomp_replay.execution.options import add_backend_options, backend_from_args, make_backend

__all__ = ["Backend", "Job", "JobResult", "LocalBackend", "add_backend_options",
           "backend_from_args", "make_backend", "replace_atomic", "run_jobs"]
