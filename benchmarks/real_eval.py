"""Real-frame perception and belief against ground truth: the OSD figures, today's pipeline beside the new.

Two pipelines, both through ``perceive``'s stages:
  * ``main`` -- colour-edge patches scored by the simulation-trained pair model (today's main);
  * ``new``  -- surface patches scored by the pair model trained on the OSD learn split
    (``PerceptionConfig(segmenter="auto")`` on frames without a pose, the default).
Two evaluation sets:
  * ``test``  -- the OSD test frames in ``<data>/osd`` (test18, test42): looked at, never trained
    or tuned on; ``new`` uses the shipped real model, trained on all learn frames;
  * ``learn-cv`` -- the 45 frames of ``<data>/osd-learn``, each scored by a model trained (with
    the shipped recipe, read from the model's meta) on the other folds: 5 folds by frame.
    ``main``'s model never saw a real frame, so it is used as shipped.

Per frame and pooled: the standard unseen-object metrics (overlap and boundary P/R/F with
Hungarian matching, share of objects at F > 0.75; ``perception.metrics``) of the belief's most
likely composition and their expectation over the belief's compositions; pair ROC AUC inside
candidate groups; Brier of the belief's same-object marginals and of the pair model's raw
P(c_ij = 1) over all evaluated patch pairs, split by where the pairs lie (different candidate
groups, a candidate connection, joined only through other patches); patches per true object;
patch purity (share of patches with >= 95% of their pixels on one label); perceive + belief
seconds on one thread (CPU seconds, which the time target is checked on, and wall seconds).
The belief runs with the real-frame pair log-odds scale (``belief.params.real_frame_params``,
chosen by ``benchmarks/belief_calibration.py`` on the learn split) wherever the real-frame model
scores the patches, with the paper's chain elsewhere.
"Pooled" figures are means over frames as the OSD/OCID papers average them, the share at 0.75 also
over all objects, AUC and Brier over all pairs.

    .venv/bin/python benchmarks/real_eval.py [--quick] [--seed S] [--data ../shared/data]
                                             [--pipelines main,new] [--sets test,learn-cv]

Writes benchmarks/results/real_eval.json.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # "on one core": before numpy starts its pools

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = Path(os.environ.get("OBJCOMP_SHARED_DATA", REPO.parent / "shared" / "data"))
N_FOLDS = 5
PIPELINES = ("main", "new")
SETS = ("test", "learn-cv")
KINDS = ("cross_group", "direct", "transitive")  # evaluated pair kinds (see frame_row)
TARGETS = {"overlap_f": 0.85, "detected_share": 0.80, "pair_auc": 0.97, "time_s": 0.5}


def pipeline_config(pipeline: str):
    from objcomp_replay.perception import PerceptionConfig

    return PerceptionConfig(segmenter="colour" if pipeline == "main" else "auto")


def shipped_real_settings(cfg):
    """The training recipe of the shipped real-frame model (its meta), for the fold models."""
    from objcomp_replay.perception.training import TrainingSettings

    meta_path = cfg.surface_pair_model_path.with_name(cfg.surface_pair_model_path.stem + ".meta.json")
    doc = json.loads(meta_path.read_text())["settings"]
    fields = TrainingSettings.__dataclass_fields__
    kw = {k: (tuple(tuple(x) if isinstance(x, list) else x for x in v) if isinstance(v, list) else v)
          for k, v in doc.items() if k in fields}
    return TrainingSettings(**kw)


def fold_models(learn_dir: Path, names: tuple[str, ...], cfg) -> dict[str, object]:
    """Model for each learn frame, trained without that frame's fold."""
    from objcomp_replay.evaluation.training_pairs import collect_real_pairs
    from objcomp_replay.perception.training import cross_validated_predictions, frame_folds

    data = collect_real_pairs(learn_dir, names, cfg)
    _, models = cross_validated_predictions(data, shipped_real_settings(cfg), N_FOLDS)
    fold_of = frame_folds(data.scene, N_FOLDS)
    return {name: models[fold_of.get(k, 0)] for k, name in enumerate(names)}


def frame_row(percept, seg, belief, labels: np.ndarray) -> tuple[dict, dict]:
    """(figures of one frame, its pairs for pooling)."""
    from objcomp_replay.evaluation.labels import patch_truth as bag_truth
    from objcomp_replay.evaluation.labels import score_belief
    from objcomp_replay.evaluation.labels import evaluated_pairs
    from objcomp_replay.perception.metrics import (composition_label_image, expected_osd_scores,
                                                   osd_scores, pair_labels, patch_truth)

    truth = bag_truth(percept.patch_labels, labels, percept.n_patches)
    sizes = np.array([p.n_pixels for p in percept.patches], dtype=np.float64)
    bscore = score_belief(belief, truth, sizes, groups=percept.groups)
    marg, _, same = evaluated_pairs(belief, truth)
    idx = truth.evaluated
    iu = np.triu_indices(idx.size, k=1)
    raw = percept.pair_prob[np.ix_(idx, idx)][iu]
    if belief.labels.shape[0]:
        ml = osd_scores(composition_label_image(percept.patch_labels,
                                                belief.labels[belief.most_likely()]), labels)
    else:
        ml = osd_scores(np.zeros_like(labels), labels)
    exp = expected_osd_scores(percept.patch_labels, belief.labels, belief.weights, labels)
    t = patch_truth(percept.patch_labels, labels, percept.n_patches, 0)
    y, ok = pair_labels(seg.pairs, t)
    in_group_p = percept.pair_prob[seg.pairs[ok, 0], seg.pairs[ok, 1]]
    objects = np.unique(labels[labels >= 2])
    on_objects = np.isin(truth.object_of, objects)
    g = percept.groups[idx]
    direct = np.zeros((percept.n_patches, percept.n_patches), bool)
    e = np.asarray(percept.edges, np.int64).reshape(-1, 2)
    direct[e[:, 0], e[:, 1]] = direct[e[:, 1], e[:, 0]] = True
    # 0: different candidate groups (no composition joins them), 1: a candidate connection,
    # 2: same group, joined only through other patches
    kind = np.where((g[:, None] != g[None, :])[iu], 0,
                    np.where(direct[np.ix_(idx, idx)][iu], 1, 2))
    row = {**{f"ml_{k}": v for k, v in ml.as_dict().items()},
           **{f"exp_{k}": v for k, v in exp.items()},
           "n_patches": int(percept.n_patches), "n_objects": int(objects.size),
           "patches_per_object": float(on_objects.sum() / max(objects.size, 1)),
           "purity": float(np.mean(truth.purity[idx] >= 0.95)) if idx.size else float("nan"),
           "belief_brier": bscore.brier,
           "pair_brier": float(np.mean((raw - same) ** 2)) if same.size else float("nan"),
           "n_pairs": int(same.size), "n_group_pairs": int(ok.sum()),
           "true_mass": bscore.true_mass, "n_compositions": bscore.n_compositions}
    return row, {"belief": marg, "pair": raw, "truth": same, "group_p": in_group_p,
                 "group_y": y[ok], "kind": kind}


def run_set(set_name: str, pipeline: str, frames: list, params, seed: int,
            models: dict | None) -> tuple[list[dict], dict]:
    """Every frame of one evaluation set through one pipeline."""
    from objcomp_replay.belief import estimate_belief
    from objcomp_replay.belief.params import real_frame_params
    from objcomp_replay.perception import apply_pair_model, segment_frame
    from objcomp_replay.perception.pipeline import get_pair_model
    from objcomp_replay.seeding import stage_seed

    cfg = pipeline_config(pipeline)
    rows, pooled = [], {k: [] for k in ("belief", "pair", "truth", "group_p", "group_y", "kind")}
    for name, frame, labels in frames:
        model = (models[name] if models is not None
                 else get_pair_model(cfg.pair_model_for(frame.T_world_camera is not None)))
        t0, c0 = time.perf_counter(), time.process_time()
        seg = segment_frame(frame.rgb, frame.depth, frame.K, frame.T_world_camera, cfg)
        percept = apply_pair_model(seg, model, cfg.eps)
        t1 = time.perf_counter()
        # the real-frame pair log-odds scale wherever the real-frame model scores the patches
        real = models is not None or (cfg.pair_model_for(frame.T_world_camera is not None)
                                      == cfg.surface_pair_model_path)
        belief = estimate_belief(percept, [], params=real_frame_params(params) if real else params,
                                 seed=stage_seed(seed, 0, f"belief:{name}"))
        t2, c2 = time.perf_counter(), time.process_time()
        row, pairs = frame_row(percept, seg, belief, labels)
        rows.append({"set": set_name, "pipeline": pipeline, "frame": name, **row,
                     "perceive_s": t1 - t0, "belief_s": t2 - t1, "time_s": t2 - t0,
                     "cpu_s": c2 - c0})
        for k, v in pairs.items():
            pooled[k].append(v)
    return rows, {k: np.concatenate(v) if v else np.zeros(0) for k, v in pooled.items()}


def summarise(rows: list[dict], pooled: dict) -> dict:
    from objcomp_replay.evaluation.labels import reliability
    from objcomp_replay.perception.metrics import probability_quality

    def mean(key: str) -> float:
        v = np.array([r[key] for r in rows], dtype=np.float64)
        v = v[np.isfinite(v)]
        return float(v.mean()) if v.size else float("nan")

    out = {k: mean(k) for k in rows[0] if isinstance(rows[0][k], float)} if rows else {}
    n_obj = sum(r["ml_n_true"] for r in rows)
    out["ml_detected_share_objects"] = sum(r["ml_n_detected"] for r in rows) / max(n_obj, 1)
    out["frames"] = len(rows)
    out["time_s_median"] = float(np.median([r["time_s"] for r in rows])) if rows else float("nan")
    out["cpu_s_max"] = float(np.max([r["cpu_s"] for r in rows])) if rows else float("nan")
    q = probability_quality(pooled["group_y"], pooled["group_p"])
    out["pair_auc"], out["pair_ece_in_group"] = q["auc"], q["ece"]
    for key in ("belief", "pair"):
        y, p = pooled["truth"], pooled[key]
        out[f"{key}_brier_pooled"] = float(np.mean((p - y) ** 2)) if y.size else float("nan")
        # where the Brier comes from: (sum of squared errors of a kind) / all evaluated pairs
        for k, name in enumerate(KINDS):
            sel = pooled["kind"] == k
            out[f"{key}_brier_{name}"] = float(np.sum((p[sel] - y[sel]) ** 2) / max(y.size, 1))
            out[f"n_pairs_{name}"] = int(sel.sum())
            out[f"same_share_{name}"] = float(y[sel].mean()) if sel.any() else float("nan")
        table, ece = reliability(p, y)
        out[f"{key}_ece"] = ece
        out[f"{key}_reliability"] = table
    return out


LINES = [("overlap P / R / F (most likely)", ("ml_overlap_precision", "ml_overlap_recall",
                                              "ml_overlap_f")),
         ("boundary P / R / F (most likely)", ("ml_boundary_precision", "ml_boundary_recall",
                                               "ml_boundary_f")),
         ("objects at F > 0.75 (frame mean)", ("ml_detected_share",)),
         ("objects at F > 0.75 (all objects)", ("ml_detected_share_objects",)),
         ("expected overlap F over the belief", ("exp_overlap_f",)),
         ("expected boundary F over the belief", ("exp_boundary_f",)),
         ("pair AUC inside candidate groups", ("pair_auc",)),
         ("Brier: belief marginals / pair model", ("belief_brier_pooled", "pair_brier_pooled")),
         ("ECE: belief marginals / pair model", ("belief_ece", "pair_ece")),
         ("Brier part, pairs in other groups b/p", ("belief_brier_cross_group",
                                                  "pair_brier_cross_group")),
         ("Brier part, candidate connections b/p", ("belief_brier_direct", "pair_brier_direct")),
         ("Brier part, joined via others b/p", ("belief_brier_transitive",
                                                "pair_brier_transitive")),
         ("pairs: other group / direct / via others", ("n_pairs_cross_group", "n_pairs_direct",
                                                        "n_pairs_transitive")),
         ("patches per true object", ("patches_per_object",)),
         ("patch purity (share >= 0.95)", ("purity",)),
         ("perceive + belief s, wall mean / median", ("time_s", "time_s_median")),
         ("perceive + belief s, CPU mean / max", ("cpu_s", "cpu_s_max"))]


def print_frames(rows: list[dict]) -> None:
    head = (f"{'set':<8} {'pipe':<4} {'frame':<8} {'patch':>5} {'obj':>3} {'p/obj':>5} "
            f"{'pur':>5} {'ov P':>5} {'ov R':>5} {'ov F':>5} {'bd F':>5} {'%75':>5} {'E[F]':>5} "
            f"{'Br bel':>6} {'Br pair':>7} {'time':>5}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['set']:<8} {r['pipeline']:<4} {r['frame']:<8} {r['n_patches']:>5} "
              f"{r['n_objects']:>3} {r['patches_per_object']:>5.1f} {r['purity']:>5.2f} "
              f"{r['ml_overlap_precision']:>5.3f} {r['ml_overlap_recall']:>5.3f} "
              f"{r['ml_overlap_f']:>5.3f} {r['ml_boundary_f']:>5.3f} {r['ml_detected_share']:>5.2f} "
              f"{r['exp_overlap_f']:>5.3f} {r['belief_brier']:>6.3f} {r['pair_brier']:>7.3f} "
              f"{r['time_s']:>5.2f}")


def print_summary(summary: dict) -> None:
    cols = [(s, p) for s in SETS for p in PIPELINES if f"{s}/{p}" in summary]
    print()
    print(f"{'measure':<38}" + "".join(f"{s + ' ' + p:>22}" for s, p in cols))
    for label, keys in LINES:
        cells = []
        for s, p in cols:
            d = summary[f"{s}/{p}"]
            cells.append(" / ".join(f"{d[k]:.3f}" if isinstance(d[k], float) else str(d[k])
                                    for k in keys))
        print(f"{label:<38}" + "".join(f"{c:>22}" for c in cells))
    for s, p in cols:
        d = summary[f"{s}/{p}"]
        print(f"{s} {p} belief reliability: " + "  ".join(
            f"[{b['lo']:.1f},{b['hi']:.1f}) n={b['n']} p={b['mean_pred']:.2f} obs={b['freq']:.2f}"
            for b in d["belief_reliability"]))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the shared data folder")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="smaller MCMC settings (smoke run)")
    ap.add_argument("--pipelines", default=",".join(PIPELINES))
    ap.add_argument("--sets", default=",".join(SETS))
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "real_eval.json")
    args = ap.parse_args(argv)
    pipelines = [p for p in args.pipelines.split(",") if p]
    sets = [s for s in args.sets.split(",") if s]
    if set(pipelines) - set(PIPELINES) or set(sets) - set(SETS):
        print(f"real_eval: error: pipelines are {PIPELINES}, sets {SETS}", file=sys.stderr)
        return 2
    if not (args.data / "osd").is_dir() or ("learn-cv" in sets and not (args.data / "osd-learn").is_dir()):
        print(f"real_eval: error: shared data not found under {args.data} (needs osd/ and "
              "osd-learn/)", file=sys.stderr)
        return 2
    import cv2

    from objcomp_replay.belief import MCMCParams
    from objcomp_replay.errors import ObjcompError
    from objcomp_replay.sources.osd import load_osd_frame, osd_frame_names

    cv2.setNumThreads(1)
    params = MCMCParams(n_samples=500, n_ess=50, n_start=20) if args.quick else MCMCParams()
    t = time.perf_counter()
    frames = {
        "test": [(n, *load_osd_frame(args.data / "osd", n))
                 for n in osd_frame_names(args.data / "osd") if n.startswith("test")],
        "learn-cv": [(n, *load_osd_frame(args.data / "osd-learn", n))
                     for n in osd_frame_names(args.data / "osd-learn")] if "learn-cv" in sets else [],
    }
    rows, summary = [], {}
    try:
        for p in pipelines:  # first calls compile the belief's numba kernels: not timed
            warm = frames["test"][:1] or frames["learn-cv"][:1]
            run_set("warm-up", p, warm, params, args.seed, None)
        for s in sets:
            for p in pipelines:
                models = None
                if s == "learn-cv" and p == "new":
                    names = tuple(n for n, _, _ in frames[s])
                    models = fold_models(args.data / "osd-learn", names, pipeline_config(p))
                r, pooled = run_set(s, p, frames[s], params, args.seed, models)
                rows += r
                summary[f"{s}/{p}"] = summarise(r, pooled)
    except (ObjcompError, FileNotFoundError) as exc:
        print(f"real_eval: error: {exc}", file=sys.stderr)
        return 2
    print_frames(rows)
    print_summary(summary)
    verdict = {}
    for key, d in summary.items():
        if key.endswith("/new"):
            # one core: the process is single-threaded (OMP, OpenCV), so its CPU seconds are the
            # time on one core; wall time is printed too but counts other users of the machine
            m = {"overlap_f": d["ml_overlap_f"], "detected_share": d["ml_detected_share"],
                 "pair_auc": d["pair_auc"], "time_s": d["cpu_s"]}
            verdict[key] = {k: {"target": TARGETS[k], "measured": v,
                                "met": bool(v <= TARGETS[k] if k == "time_s" else v >= TARGETS[k])}
                            for k, v in m.items()}
            verdict[key]["belief_brier_le_pair"] = {
                "measured": [d["belief_brier_pooled"], d["pair_brier_pooled"]],
                "met": bool(d["belief_brier_pooled"] <= d["pair_brier_pooled"])}
            print(f"targets {key}: " + ", ".join(
                f"{k} {'met' if v['met'] else 'NOT met'}" for k, v in verdict[key].items()))
    from objcomp_replay.belief.params import REAL_FRAME_PAIR_LOGIT_SCALE

    result = {"params": asdict(params), "real_frame_pair_logit_scale": REAL_FRAME_PAIR_LOGIT_SCALE,
              "seed": args.seed, "quick": args.quick, "rows": rows,
              "summary": summary, "targets": verdict, "seconds": time.perf_counter() - t}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, default=float))
    print(f"wrote {args.out.relative_to(REPO) if args.out.is_relative_to(REPO) else args.out} "
          f"in {result['seconds']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
