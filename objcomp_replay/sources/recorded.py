"""What every recorded frame source shares: no physical state to record, the workspace taken from
each percept (a real session's, ``episode.step``), and -- for sources whose frames are addressable
by index (a PNG folder, the OSD frames) -- the walk over them.

One copy of this block instead of one per source (issue 25): a new source of stored frames writes
``n_frames`` and ``load(i)`` and inherits the rest.
"""

from __future__ import annotations

import numpy as np

from objcomp_replay.types import Frame, Workspace


class RecordedFrames:
    """A source of frames recorded earlier: nothing to snapshot, no workspace of its own."""

    def state(self) -> np.ndarray | None:
        return None  # only a simulator has a physical state to record with the frame

    def workspace(self) -> Workspace | None:
        return None  # from each percept, like every real session (episode.step)


class IndexedFrames(RecordedFrames):
    """Frames ``load(0) .. load(n_frames - 1)``, handed to the step loop in that order."""

    stage = "read"
    _next = 0  # index of the frame ``next_frame`` hands out next (per instance once it moves)

    @property
    def n_frames(self) -> int:
        raise NotImplementedError

    def load(self, i: int) -> Frame:
        raise NotImplementedError

    def next_frame(self) -> Frame | None:
        if self._next >= self.n_frames:
            return None
        frame = self.load(self._next)
        self._next += 1
        return frame
