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
from pathlib import Path

import numpy as np
import pandas as pd

from objcomp_replay.evaluation.labels import patch_truth
from objcomp_replay.replay.reader import EpisodeReader

OUT = Path(__file__).resolve().parent / "results" / "grasp_truth_eval.json"


def grasp_class(hypothesis: tuple[int, ...], object_of: np.ndarray) -> str:
    objs = {int(object_of[p]) for p in hypothesis}
    if len(objs) > 1 or -1 in objs:
        return "merged" if len(objs - {-1}) > 1 else "unlabelled"
    (o,) = objs
    whole = set(np.flatnonzero(object_of == o).tolist())
    return "object" if whole == set(hypothesis) else "part"


def rows_of(path: Path) -> list[dict]:
    reader = EpisodeReader(path)
    rows = []
    for rec in reader.steps():
        d = rec.decision
        if d.stop or d.action.kind != "grasp" or rec.frame.gt_body is None:
            continue
        gt = np.where(rec.frame.gt_body >= 0, rec.frame.gt_body + 1, 0)
        truth = patch_truth(rec.percept.patch_labels, gt, rec.percept.n_patches)
        h = rec.belief.hypotheses[d.action.target]
        rows.append({"episode": path.stem, "method": reader.config.method, "step": rec.step,
                     "class": grasp_class(h, truth.object_of), "success": bool(rec.outcome.success),
                     "lifted": len(rec.outcome.lifted_bodies), "reward": rec.outcome.reward,
                     "hyp_prob": float(rec.belief.hypothesis_prob[d.action.target])})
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
