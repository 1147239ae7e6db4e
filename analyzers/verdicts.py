"""The wording rule of the reproduction, applied mechanically to one contrast.

Registered in ``docs/reproduction.md`` before the final runs:

- **reproduced** only where the registered primary test, Holm-adjusted across every contrast of
  the report, rejects at alpha (``p_holm < alpha``);
- **not reproduced** where the bootstrap interval of the mean paired difference excludes the
  paper's effect. The paper states a direction, never a size (its figures give no numbers), so its
  effect is "the later method earns more"; the interval excludes it when its upper end is at or
  below 0. A bootstrap interval on fewer than ``MIN_SCENES_TO_EXCLUDE`` scenes is not trusted for
  this (percentile-type intervals under-cover badly on a handful of values);
- **unresolved** otherwise (including a test or interval with no answer).
"""

from __future__ import annotations

import math

from analyzers.paired import ALPHA

REPRODUCED = "reproduced"
NOT_REPRODUCED = "not reproduced"
UNRESOLVED = "unresolved"
#: the paper's effect: a positive mean paired difference (it reports direction and p only)
PAPER_EFFECT_BOUND = 0.0
#: fewest scenes on which an interval may decide "not reproduced" (fixed with the registration,
#: not measured: a rule against calling a smoke test a finding)
MIN_SCENES_TO_EXCLUDE = 10


def verdict(p_holm: float, ci_high: float, n_scenes: int, *, alpha: float = ALPHA,
            paper_effect_bound: float = PAPER_EFFECT_BOUND) -> str:
    """``reproduced`` / ``not reproduced`` / ``unresolved`` for one registered contrast."""
    if not math.isnan(p_holm) and p_holm < alpha:
        return REPRODUCED
    if n_scenes >= MIN_SCENES_TO_EXCLUDE and not math.isnan(ci_high) \
            and ci_high <= paper_effect_bound:
        return NOT_REPRODUCED
    return UNRESOLVED


__all__ = ["MIN_SCENES_TO_EXCLUDE", "NOT_REPRODUCED", "PAPER_EFFECT_BOUND", "REPRODUCED",
           "UNRESOLVED", "verdict"]
