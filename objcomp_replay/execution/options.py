"""``--backend {local,ray}`` and ``--ray-address``, shared by every command that runs batches."""

from __future__ import annotations

import argparse

from objcomp_replay.errors import InputError
from objcomp_replay.execution.base import Backend

BACKENDS = ("local", "ray")


WORKERS_HELP = "worker processes (default: 1 locally, one per CPU of the Ray cluster)"


def add_backend_options(p: argparse.ArgumentParser, *, what: str = "the batch") -> None:
    """The two options, in their own help group (``--workers`` stays where each command has it)."""
    g = p.add_argument_group("where to run")
    g.add_argument("--backend", choices=BACKENDS, default="local",
                   help=f"run {what} in local processes (default) or on Ray "
                   "(pip install 'objcomp-replay[ray]')")
    g.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="with --backend ray: 'auto' or ray://HOST:PORT joins an existing cluster; "
                   "default: start a local Ray with this machine's cores")


def make_backend(name: str = "local", *, workers: int | None = None,
                 ray_address: str | None = None) -> Backend:
    """A backend by name. ``workers`` None: 1 locally, every CPU of the cluster on Ray."""
    if name == "local":
        if ray_address is not None:
            raise InputError("--ray-address needs --backend ray")
        from objcomp_replay.execution.local import LocalBackend

        return LocalBackend(workers or 1)
    if name == "ray":
        from objcomp_replay.execution.ray_backend import RayBackend

        return RayBackend(workers, ray_address)
    raise InputError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")


def backend_from_args(args: argparse.Namespace) -> Backend:
    """The backend the command line asked for (``--workers`` counts on both; see make_backend)."""
    return make_backend(args.backend, workers=getattr(args, "workers", None),
                        ray_address=args.ray_address)
