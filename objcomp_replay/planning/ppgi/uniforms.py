"""Uniform random numbers for a model's ``step_array``, drawn into memory the model keeps.

A plan calls a model's step some hundreds to thousands of times, each drawing a block of
uniforms the compiled step reads once. Drawn as fresh arrays, those blocks (tens of megabytes
per plan) make the allocator map and hand back memory over and over, and every 4 KiB page
touched again costs the kernel a page fault: measured, a quarter of a manipulation plan's CPU
time (72 000 faults) and a tenth of a RockSample(7,8) horizon-20 plan's. Writing each block into
one buffer that grows to the largest block removes them (4 000 faults left, the plans' other
arrays) and changes no number: ``Generator.random(out=...)`` draws exactly what
``Generator.random(n)`` draws and leaves the generator in the same state.
"""

from __future__ import annotations

import numpy as np


class UniformBuffer:
    """``draw(n, rng)`` is ``rng.random(n)`` written into a kept buffer.

    The returned array is a view that the next ``draw`` overwrites: for a step that reads its
    uniforms during the call only. One buffer per model, and a model stepped by one thread at a
    time (a plan's own calls are sequential; parallel batches run in separate processes).
    """

    def __init__(self) -> None:
        self._buf = np.empty(0, dtype=np.float64)

    def __getstate__(self) -> dict[str, object]:  # a model sent to another process carries no scratch numbers
        return {}

    def __setstate__(self, state: dict[str, object]) -> None:
        self._buf = np.empty(0, dtype=np.float64)

    def draw(self, n: int, rng: np.random.Generator) -> np.ndarray:
        if self._buf.size < n:  # grow geometrically: a few allocations per model at most
            self._buf = np.empty(max(n, 2 * self._buf.size), dtype=np.float64)
        out = self._buf[:n]
        rng.random(out=out)
        return out
