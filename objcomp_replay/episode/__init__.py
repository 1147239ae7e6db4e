"""One decision step (``episode.step``, sim-free), the typed tasks (``episode.task``), the closed
loop of one simulated episode (``episode.runner``) and batches of them (``episode.batch``).

The loop names load lazily: importing the step core (as the bag importer and every replay do)
must not import the simulator and with it pybullet.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_LAZY = {"EpisodeResult": "objcomp_replay.episode.runner",
         "run_episode": "objcomp_replay.episode.runner",
         "episode_name": "objcomp_replay.episode.runner",
         "run_batch": "objcomp_replay.episode.batch",
         "summarise": "objcomp_replay.episode.batch"}

__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
