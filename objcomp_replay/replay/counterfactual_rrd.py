"""Counterfactual choices in a Rerun recording, next to the executed one, for the viewer.

Its own ``RecordingStream`` (never the global one), a deterministic recording id and no log-time
columns, so the same table gives the same .rrd; the blueprint is saved in the file so
``rerun OUT.rrd`` opens frame, values and decisions side by side.
"""

from __future__ import annotations

import json
import uuid
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from objcomp_replay.types import StepRecord

METHOD_COLOURS = {"best-segmentation": (140, 140, 140), "max-utility": (76, 114, 176),
                  "pomdp": (221, 132, 82), "pomdp-hallucination": (196, 78, 82)}


def _blueprint(methods: Sequence[str]) -> rrb.Blueprint:
    bars = [rrb.BarChartView(origin=f"values/{m}", name=f"{m} values") for m in methods]
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Vertical(rrb.Spatial2DView(origin="frame", name="frame and patches"),
                     rrb.TextLogView(origin="decisions", name="decisions")),
        rrb.Vertical(rrb.TimeSeriesView(origin="value", name="value of the chosen action"),
                     *bars)))


class CounterfactualRrdWriter:
    """Log one recorded step and its counterfactual rows at a time; ``close`` finishes the file."""

    def __init__(self, path: str | Path, episode: str, methods: Sequence[str]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.methods = list(methods)
        rec_id = uuid.uuid5(uuid.NAMESPACE_URL, f"objcomp-replay/counterfactual/{episode}")
        self.rec = rr.RecordingStream("objcomp-replay-counterfactual", recording_id=rec_id,
                                      send_properties=False)
        self.rec.set_log_time_enabled(False)
        self.rec.save(self.path, default_blueprint=_blueprint(self.methods))
        for m in self.methods:
            colour = METHOD_COLOURS.get(m, (200, 200, 200))
            self.rec.log(f"value/{m}", rr.SeriesLines(colors=[colour], names=[m]), static=True)

    def log_step(self, record: StepRecord, rows: list[dict[str, Any]]) -> None:
        rec = self.rec
        rec.set_time("step", sequence=int(record.step))
        rec.log("frame/rgb", rr.Image(record.frame.rgb))
        labels = np.asarray(record.percept.patch_labels, dtype=np.int32)
        rec.log("frame/patches", rr.SegmentationImage((labels + 1).astype(np.uint16), opacity=0.4))
        executed = record.decision
        rec.log("decisions", rr.TextLog(
            f"step {record.step} executed ({executed.method}): {executed.action.label} "
            f"value {executed.value:.3f}", level=rr.TextLogLevel.INFO))
        for row in rows:
            mark = "agrees" if row["agrees"] else "DIFFERS"
            rec.log("decisions", rr.TextLog(
                f"step {record.step} {row['method']}: {row['action']} ({row['action_key']}) "
                f"value {row['value']:.3f} [{mark}]",
                level=rr.TextLogLevel.INFO if row["agrees"] else rr.TextLogLevel.WARN))
            rec.log(f"value/{row['method']}", rr.Scalars([float(row["value"])]))
            values = np.asarray(json.loads(row["values"]), dtype=np.float64)
            if values.size:
                rec.log(f"values/{row['method']}", rr.BarChart(values))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()
