"""Labelled pictures for the Rerun viewer that its stock views cannot draw legibly.

Rerun 0.41's ``BarChart`` draws bars over an index axis without names: a reader sees "bar 3 is
tallest" and must look up what bar 3 was. Here action values are drawn as horizontal bars in a 2D
space, one row per candidate, each labelled with the action's name and value, the chosen one in
the highlight colour and marked "chosen". Also: a caption for image panels (the weight of a
composition, shown in the view itself because view titles are static and get cut in grids), using
the one colour per method of every view and figure (objcomp_replay.colours).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from objcomp_replay.colours import method_colour

CHOSEN_COLOUR = (255, 40, 200)
BAR_COLOUR = (150, 170, 190)
BAR_WIDTH = 100.0  # 2D units of the longest bar
ROW = 12.0  # 2D units per candidate row
MIN_BAR = 0.6  # a zero value still draws a visible stub (units)


def value_bars(labels: Sequence[str], values: Sequence[float], chosen: int | None, *,
               colour: tuple[int, int, int] = BAR_COLOUR) -> rr.Boxes2D:
    """Horizontal bars, row ``i`` for candidate ``i``, labelled "name  +value" (chosen marked).

    Lengths are scaled so the largest |value| spans ``BAR_WIDTH`` units; negative values extend
    left of zero. An empty candidate list gives an empty archetype (clears the view's bars).
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    if v.size == 0:
        return rr.Boxes2D(mins=np.zeros((0, 2)), sizes=np.zeros((0, 2)))
    finite = np.where(np.isfinite(v), v, 0.0)
    scale = BAR_WIDTH / max(float(np.abs(finite).max()), 1e-12)
    length = finite * scale
    x0 = np.minimum(length, 0.0)
    width = np.maximum(np.abs(length), MIN_BAR)
    rows = np.arange(v.size, dtype=np.float64) * ROW
    mins = np.stack([x0, rows], axis=1)
    sizes = np.stack([width, np.full(v.size, ROW * 0.7)], axis=1)
    texts = [f"{name}  {val:+.3f}" + ("  <- chosen" if i == chosen else "")
             for i, (name, val) in enumerate(zip(labels, v))]
    colours = [CHOSEN_COLOUR if i == chosen else colour for i in range(v.size)]
    radii = [1.2 if i == chosen else 0.5 for i in range(v.size)]
    return rr.Boxes2D(mins=mins, sizes=sizes, labels=texts, colors=colours, radii=radii,
                      show_labels=True)


def caption(text: str, *, at: tuple[float, float] = (6.0, 14.0),
            colour: tuple[int, int, int] = (255, 255, 255)) -> rr.Points2D:
    """A text label pinned at pixel ``at`` of an image view (e.g. a composition's weight)."""
    return rr.Points2D([at], radii=0.5, colors=[colour], labels=[text], show_labels=True)
