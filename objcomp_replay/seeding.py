"""Seeds derived from (episode seed, step, stage), so every random stage is reproducible on its own.

A replay that re-runs only the belief of step 4 must draw exactly the numbers the episode drew,
without replaying the stages before it; deriving each stage's seed from its coordinates (instead of
threading one generator through the loop) is what makes that possible.
"""

from __future__ import annotations

import zlib

import numpy as np


def stage_seed(episode_seed: int, step: int, stage: str) -> int:
    """A 63-bit seed for one stage of one step, stable across processes and Python versions."""
    ss = np.random.SeedSequence([int(episode_seed) & 0xFFFFFFFF, int(step) & 0xFFFFFFFF,
                                 zlib.crc32(stage.encode("utf-8"))])
    return int(ss.generate_state(1, dtype=np.uint64)[0]) & ((1 << 63) - 1)


def stage_rng(episode_seed: int, step: int, stage: str) -> np.random.Generator:
    """A fresh generator for one stage of one step."""
    return np.random.default_rng(stage_seed(episode_seed, step, stage))
