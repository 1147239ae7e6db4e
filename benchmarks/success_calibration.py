"""The planner's grasp-success model against the physics it is evaluated in (issue 23 item 5).

For every executed grasp of the simulated recordings in the given folders (TRAINING suites only:
the script refuses ``*-v2`` recordings), two predictions of the §5 model
(``planning.manipulation.success``: quality x 0.95 e^(-1.5 occlusion), 0 when infeasible) are set
against the realised outcome (the move took an object off the table):

- ``planned``: what the method itself expected, its decision's value (in clearing the value of an
  off-table move is its success probability; Best segmentation's under its one composition,
  Maximum utility's averaged over the belief);
- ``truth``: the same model told the truth, i.e. applied to the true object(s) under the grasped
  patches (majority ground-truth object of each patch): the best over those objects of grasp
  quality on the object's visible patches x the occlusion factor of the object, times the grasp's
  feasibility as the planner judged it.

Grasps are classed as in ``benchmarks/grasp_truth_eval.py`` (``object`` = exactly one true
object's patches, ``part`` = some of one object's, ``merged`` = patches of several) and binned by
the grasped hypothesis's occlusion. Writes a calibration table (markdown) and a reliability
figure, with Wilson 95 % intervals of the realised rates and n per cell:

    python benchmarks/success_calibration.py DIR [DIR ...] --md docs/success-calibration-table.md \
        --png docs/images/success-reliability.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from clearing_mechanism import wilson  # noqa: E402
from grasp_truth_eval import grasp_class  # noqa: E402

from objcomp_replay.evaluation.labels import patch_truth  # noqa: E402
from objcomp_replay.replay.reader import EpisodeReader  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "success_calibration.json"
OCC_BINS = (0.0, 0.1, 0.3, 1.0001)  # occlusion of the grasped hypothesis
OCC_LABELS = ("occ<0.1", "0.1-0.3", ">=0.3")


def truth_prediction(rec, k: int, object_of: np.ndarray, table, config
                     ) -> tuple[float, float, float, bool]:
    """The success model applied to the true object(s) under hypothesis ``k``'s grasp.

    Returns (prediction, quality, occlusion of that object, feasible as the planner judged it);
    the object is the one the model gives the best success (as the POMDP's dynamics pick it)."""
    from objcomp_replay.belief.occlusion import hypothesis_occlusion
    from objcomp_replay.planning.manipulation.grasps import top_down_grasp
    from objcomp_replay.planning.manipulation.quality import grasp_quality
    from objcomp_replay.planning.manipulation.success import success_probability

    geo = table.geometry[k]
    if geo is None:
        return 0.0, 0.0, 1.0, False
    ok = bool(table.feasible[k] and not table.blockers[k].any() and not table.repeat[k])
    best, best_q, best_occ = -1.0, 0.0, 1.0
    for o in sorted({int(object_of[p]) for p in table.hypotheses[k]} - {-1}):
        patches = tuple(int(p) for p in np.flatnonzero(object_of == o))
        pts = rec.percept.points_of(patches)
        if pts.shape[0] < 3:
            continue
        target = top_down_grasp(pts, patches, cell=config.cell)
        q = grasp_quality(geo.grasp, target, line_tolerance=config.line_tolerance)
        occ = hypothesis_occlusion(rec.percept, patches)
        pred = float(success_probability(q, occ, config.success()))
        if pred > best:
            best, best_q, best_occ = pred, float(q), float(occ)
    return (max(best, 0.0) if ok else 0.0), best_q, best_occ, ok


def rows_of(path: Path) -> list[dict]:
    from objcomp_replay.episode.step import planner_config
    from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table

    reader = EpisodeReader(path)
    config = reader.config
    if config.suite.endswith("-v2"):
        raise SystemExit(f"{path}: {config.suite} is an evaluation suite; calibrate on training "
                         "suites only")
    planner = planner_config(config)
    rows = []
    for rec in reader.steps():
        d = rec.decision
        if d.stop or d.action.kind != "grasp" or rec.frame.gt_body is None:
            continue
        gt = np.where(rec.frame.gt_body >= 0, rec.frame.gt_body + 1, 0)
        truth = patch_truth(rec.percept.patch_labels, gt, rec.percept.n_patches)
        k = d.action.target
        table = build_hypothesis_table(rec.percept, rec.belief, list(rec.history), planner)
        planned = float(d.value) if config.task == "clearing" else float("nan")
        rows.append({"episode": path.stem, "suite": config.suite, "noise": config.camera_noise,
                     "method": config.method, "step": rec.step,
                     "class": grasp_class(rec.belief.hypotheses[k], truth.object_of),
                     "occlusion": float(table.occlusion[k]),
                     "planned": planned,
                     **dict(zip(("truth", "truth_quality", "truth_occlusion", "feasible"),
                                truth_prediction(rec, k, truth.object_of, table, planner))),
                     "success": bool(rec.outcome.success),
                     "n_lifted": len(rec.outcome.lifted_bodies)})
    return rows


def cell(t: pd.DataFrame) -> dict:
    n, k = len(t), int(t["success"].sum())
    lo, hi = wilson(k, n)
    return {"n": n, "realised": k / n if n else float("nan"), "lo": lo, "hi": hi,
            "planned": float(t["planned"].mean()), "truth": float(t["truth"].mean())}


def table_md(t: pd.DataFrame) -> str:
    lines = ["| grasp class | occlusion | n | realised success (95 % Wilson) | model, planned | "
             "model, told the truth |", "|---|---|---:|---|---:|---:|"]
    for cls in ("object", "part", "merged", "unlabelled"):
        sub = t[t["class"] == cls]
        if sub.empty:
            continue
        for label in (*OCC_LABELS, "all"):
            s = sub if label == "all" else sub[sub["occ_bin"] == label]
            if s.empty:
                continue
            c = cell(s)
            lines.append(f"| {cls} | {label} | {c['n']} | {c['realised']:.2f} "
                         f"[{c['lo']:.2f}, {c['hi']:.2f}] | {c['planned']:.2f} | {c['truth']:.2f} |")
    c = cell(t)
    lines.append(f"| all | all | {c['n']} | {c['realised']:.2f} [{c['lo']:.2f}, {c['hi']:.2f}] | "
                 f"{c['planned']:.2f} | {c['truth']:.2f} |")
    return "\n".join(lines)


def candidates_md(t: pd.DataFrame) -> str:
    """Brier score of the truth-told model and of one-parameter variants, per class: the
    quality enters as q ** gamma (gamma = 1 is the model; gamma = 0 ignores the grasp's fit to
    the object, as a rigid object lifted by any part would)."""
    from objcomp_replay.planning.manipulation.success import SuccessParams, occlusion_factor

    params = SuccessParams()
    y = t["success"].to_numpy(dtype=np.float64)
    f = np.asarray(occlusion_factor(t["truth_occlusion"].to_numpy(), params))
    ok = t["feasible"].to_numpy(dtype=bool)
    q = t["truth_quality"].to_numpy(dtype=np.float64)
    lines = ["| quality exponent gamma | Brier, all | " + " | ".join(
        f"Brier, {c} (n={int((t['class'] == c).sum())})"
        for c in ("object", "part", "merged") if (t["class"] == c).any()) + " |"]
    lines.append("|---" * (1 + len(lines[0].split("|")) - 3) + "|")
    for gamma in (1.0, 0.5, 0.25, 0.0):
        pred = ok * f * q ** gamma
        cells = [f"{np.mean((pred - y) ** 2):.3f}"]
        for c in ("object", "part", "merged"):
            m = (t["class"] == c).to_numpy()
            if m.any():
                cells.append(f"{np.mean((pred[m] - y[m]) ** 2):.3f}")
        lines.append(f"| {gamma:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def reliability(t: pd.DataFrame, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), sharey=True)
    edges = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0001])
    colours = {"object": "tab:green", "part": "tab:orange", "merged": "tab:red",
               "unlabelled": "tab:grey"}
    for ax, col, title in ((axes[0], "planned", "the method's own prediction"),
                           (axes[1], "truth", "the model told the true objects")):
        ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--")
        for j, (cls, colour) in enumerate(colours.items()):
            sub = t[t["class"] == cls]
            for b in range(len(edges) - 1):
                s = sub[(sub[col] >= edges[b]) & (sub[col] < edges[b + 1])]
                if s.empty:
                    continue
                c = cell(s)
                x = float(s[col].mean()) + (j - 1.5) * 0.012
                ax.errorbar([x], [c["realised"]], yerr=[[c["realised"] - c["lo"]],
                            [c["hi"] - c["realised"]]], fmt="o", color=colour,
                            ms=3 + 1.2 * np.sqrt(c["n"]), capsize=2,
                            label=cls if b == 0 or not ax.get_legend_handles_labels()[1].count(cls) else None)
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles))
        ax.legend(uniq.values(), uniq.keys(), loc="lower right", fontsize=8)
        ax.set_xlim(-0.03, 1.03)
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel(f"predicted success ({col})")
        ax.set_title(title, fontsize=10)
    axes[0].set_ylabel("realised success in the physics (95 % Wilson)")
    fig.suptitle(f"Grasp-success model vs the physics, training suites ({len(t)} executed grasps;"
                 " marker area ~ n)", fontsize=10)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", type=Path, nargs="+")
    ap.add_argument("--md", type=Path, default=None)
    ap.add_argument("--png", type=Path, default=None)
    args = ap.parse_args()
    rows = [r for f in args.folders for p in sorted(f.glob("*.mcap"))
            if p.with_suffix(".row.json").exists() for r in rows_of(p)]  # finished episodes
    t = pd.DataFrame(rows)
    t["occ_bin"] = pd.cut(t["occlusion"], OCC_BINS, right=False, labels=OCC_LABELS).astype(str)
    md = table_md(t)
    print(md)
    by = t.groupby(["class"]).apply(lambda s: pd.Series(cell(s)), include_groups=False)
    print(by.to_string(float_format=lambda v: f"{v:.3f}"))
    print(candidates_md(t))
    if args.md is not None:
        args.md.parent.mkdir(parents=True, exist_ok=True)
        args.md.write_text(md + "\n")
    if args.png is not None:
        reliability(t, args.png)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"folders": [f.name for f in args.folders], "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
