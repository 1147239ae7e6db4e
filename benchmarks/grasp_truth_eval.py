"""Which hypotheses the executed grasps acted on, against the truth, and how they fared.

For every executed grasp of the recordings in a folder (e.g. ``reproduce --experiment clearing``'s
``DIR/episodes``), the grasped hypothesis is classed against the recording's ground truth
(majority object of each patch): ``object`` (exactly the patches of one true object), ``part``
(patches of one object, not all of them), ``merged`` (patches of several objects); the table gives
the share of each class and its grasp success rate per method. Printed and written to
benchmarks/results/grasp_truth_eval.json.

    .venv/bin/python benchmarks/grasp_truth_eval.py DIR
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from objcomp_replay.evaluation.labels import patch_truth
from objcomp_replay.replay.reader import EpisodeReader
from objcomp_replay.types import EpisodeConfig, StepRecord

OUT = Path(__file__).resolve().parent / "results" / "grasp_truth_eval.json"


def grasp_class(hypothesis: tuple[int, ...], object_of: np.ndarray) -> str:
    """``object`` / ``part`` / ``merged`` / ``unlabelled`` of a patch set against the truth
    (``object_of``: majority ground-truth object of each patch, -1 for none)."""
    objs = {int(object_of[p]) for p in hypothesis}
    if len(objs) > 1 or -1 in objs:
        return "merged" if len(objs - {-1}) > 1 else "unlabelled"
    (o,) = objs
    whole = set(np.flatnonzero(object_of == o).tolist())
    return "object" if whole == set(hypothesis) else "part"


@dataclass(frozen=True)
class ExecutedGrasp:
    """One executed grasp of a simulated recording, with the truth it acted on."""

    config: EpisodeConfig
    rec: StepRecord
    target: int  # index of the grasped hypothesis in ``rec.belief.hypotheses``
    object_of: np.ndarray  # majority ground-truth object of each patch of the step (-1: none)
    grasp_class: str  # ``grasp_class`` of the grasped hypothesis

    @property
    def hypothesis(self) -> tuple[int, ...]:
        return tuple(self.rec.belief.hypotheses[self.target])


def executed_grasps(path: Path) -> Iterator[ExecutedGrasp]:
    """Every executed grasp of the recording at ``path`` (not "stop", not a non-grasp action,
    only steps whose frame carries ground truth) -- the one place this benchmark and
    ``success_calibration.py`` pick and class grasps, so the two count the same grasps."""
    reader = EpisodeReader(path)
    for rec in reader.steps():
        d = rec.decision
        if d.stop or d.action.kind != "grasp" or rec.frame.gt_body is None or rec.outcome is None:
            continue
        gt = np.where(rec.frame.gt_body >= 0, rec.frame.gt_body + 1, 0)
        truth = patch_truth(rec.percept.patch_labels, gt, rec.percept.n_patches)
        k = int(d.action.target)
        yield ExecutedGrasp(reader.config, rec, k, truth.object_of,
                            grasp_class(tuple(rec.belief.hypotheses[k]), truth.object_of))


def rows_of(path: Path) -> list[dict]:
    rows = []
    for g in executed_grasps(path):
        rec, k = g.rec, g.target
        assert rec.outcome is not None  # executed_grasps keeps executed steps only
        rows.append({"episode": path.stem, "method": g.config.method, "step": rec.step,
                     "class": g.grasp_class, "success": bool(rec.outcome.success),
                     "lifted": len(rec.outcome.lifted_bodies), "reward": rec.outcome.reward,
                     "hyp_prob": float(rec.belief.hypothesis_prob[k])})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    args = ap.parse_args()
    rows = [r for p in sorted(args.folder.glob("*.mcap")) for r in rows_of(p)]
    t = pd.DataFrame(rows)
    summary = (t.groupby(["method", "class"])
               .agg(grasps=("success", "size"), success_rate=("success", "mean"),
                    mean_reward=("reward", "mean"), mean_hyp_prob=("hyp_prob", "mean"))
               .reset_index())
    summary["share"] = summary["grasps"] / summary.groupby("method")["grasps"].transform("sum")
    print(summary.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"folder": args.folder.name,
                               "summary": summary.to_dict(orient="records")}, indent=1))


if __name__ == "__main__":
    main()
