"""Labelled panels for the Rerun viewer where its stock views are not legible.

Rerun 0.41's ``BarChart`` draws bars over an index axis without names: a reader sees "bar 3 is
tallest" and must look up what bar 3 was. Here action values are a table of bars, one row per
candidate with the action's name, value and a bar, the chosen one bold and marked. Also a caption
for image views (a composition's weight, shown in the view itself because view titles are static
and get cut in grids).
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

CHOSEN_COLOUR = (255, 40, 200)
BAR_CELLS = 20  # characters of the longest bar
BAR_GLYPH, NEGATIVE_GLYPH = "\u2588", "\u2591"  # full block; light shade for values below zero


def value_table(labels: Sequence[str], values: Sequence[float] | np.ndarray, chosen: int | None, *,
                title: str = "") -> rr.TextDocument:
    """Action values as a markdown table of bars: one row per candidate with its name, value and
    a bar of block characters (light shade when negative), the chosen row bold and marked.

    Why not a 2D bar drawing: the viewer draws labels at a fixed pixel size, so a dozen labelled
    bars in a small view pile their names on top of each other; a table scrolls and stays legible.
    Rows are sorted by value (best first); ``#`` is the position in the method's candidate list.
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    lines = [f"**{title}**\n" if title else "",
             "| # | action | value | |", "|---:|---|---:|---|"]
    finite = np.where(np.isfinite(v), v, 0.0)
    top = max(float(np.abs(finite).max()), 1e-12) if v.size else 1.0
    for i in np.argsort(-finite, kind="stable"):
        cells = round(abs(finite[i]) / top * BAR_CELLS)
        bar = (BAR_GLYPH if finite[i] >= 0 else NEGATIVE_GLYPH) * max(cells, 1 if v[i] else 0)
        name, value = labels[i], f"{v[i]:+.3f}"
        if i == chosen:
            lines.append(f"| {i} | **{name}** (chosen) | **{value}** | {bar} |")
        else:
            lines.append(f"| {i} | {name} | {value} | {bar} |")
    if not v.size:
        lines.append("| | no candidates | | |")
    return rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN)


def caption(text: str, at: tuple[float, float], *,
            colour: tuple[int, int, int] = (255, 255, 255)) -> rr.Points2D:
    """A text label pinned at pixel ``at`` of an image view (e.g. a composition's weight); the
    viewer centres the label on the point, so ``at`` is usually the top centre of the image."""
    return rr.Points2D([at], radii=0.5, colors=[colour], labels=[text], show_labels=True)


def caption_point(width: int) -> tuple[float, float]:
    """Top centre of an image ``width`` pixels wide, where a caption is fully inside the view."""
    return (width / 2.0, 10.0)


def caption_above(labels: np.ndarray) -> tuple[float, float]:
    """Just above the patches (label image, -1 = none): inside a view zoomed onto them, and off
    the objects; the image's top centre when there are no patches."""
    vs, us = np.nonzero(np.asarray(labels) >= 0)
    if vs.size == 0:
        return caption_point(labels.shape[1])
    return (float(us.min() + us.max()) / 2.0, max(float(vs.min()) - 12.0, 8.0))


def open_stream(application_id: str, key: str, path: str | Path) -> rr.RecordingStream:
    """A private recording stream saving to ``path``: recording id uuid5(``key``), no automatic
    properties and no log-time column, so the same input gives the same data."""
    rec = rr.RecordingStream(application_id,
                             recording_id=uuid.uuid5(uuid.NAMESPACE_URL, f"objcomp-replay/{key}"),
                             send_properties=False)
    rec.set_log_time_enabled(False)
    rec.save(Path(path))
    return rec


def step_series(name: str, colour: Sequence[int] | None = None) -> list[Any]:
    """The static style of a per-step series: a step line (the value holds until the next step;
    a straight line between steps would invent values in between) and a point at each step, so
    a one-step series is seen too."""
    colours = [tuple(colour)] if colour is not None else None
    return [rr.SeriesLines(names=[name], colors=colours,
                           interpolation_mode=rr.components.InterpolationMode.StepAfter),
            rr.SeriesPoints(names=[name], colors=colours, markers=["circle"],
                            marker_sizes=[3.0])]


def patch_annotation(n: int) -> rr.AnnotationContext:
    """Class 0 (no patch) transparent, so a segmentation image of ``labels + 1`` tints the
    patches only, not the whole frame (without a context the viewer colours class 0 too)."""
    from objcomp_replay.colours import palette

    colours = palette(n)
    infos = [rr.AnnotationInfo(id=0, label="none", color=(0, 0, 0, 0))]
    infos += [rr.AnnotationInfo(id=i + 1, label=f"patch {i}",
                                color=tuple(int(c) for c in colours[i])) for i in range(n)]
    return rr.AnnotationContext(infos)


def step_axis(first: int, last: int) -> Any:
    """A step-timeline x range one step wider than the data on each side: over a range of
    less than a step the viewer labels every tick with the same step ("#0 #0 #0")."""
    import rerun.blueprint as rrb

    return rrb.TimeAxis(view_range=rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seq=int(first) - 1),
        end=rrb.TimeRangeBoundary.absolute(seq=max(int(last), int(first) + 1) + 1)))
