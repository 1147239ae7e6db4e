"""Real-frame calibration of the belief: the pair log-odds scale tau, chosen by frame-wise CV.

The belief's compositions follow prod_ij P(c_ij)^tau over the in-group pairs
(``MCMCParams.pair_logit_scale``, see ``belief/params.py`` for why tau < 1 may be right). This
script measures, on the 45 frames of the OSD *learn* split only (``<data>/osd-learn``; a folder
holding test frames is refused), the pooled pairwise Brier score of the belief's same-object
marginals for each tau of a grid, beside the Brier of the pair model it reads:

* **selection curve** -- every learn frame's pairs scored by a pair model trained (shipped recipe,
  Platt map included) without that frame's fold (5 folds by frame, as ``real_eval.py``); the
  belief run on those out-of-fold probabilities with each tau. The choice is the one-standard-
  error rule on the pooled belief Brier (``choose``): the tau nearest 1, the paper's chain,
  among those within one frame-level standard error of the lowest.
* **nested CV of the choice** -- for each outer fold k, tau is chosen by the same rule on the
  other four folds alone and applied to fold k (scored by the model trained without fold k): the
  pooled held-out Brier is what choosing tau this way is worth on frames the choice never saw.
  By default the four folds' results are those of the selection curve, whose pair models had
  fold k among their training frames (fold k's labels reach the choice only through them);
  ``--full-nested`` scores them with inner models trained without fold k too.

No OSD test frame is read: the held-out report on test frames is ``real_eval.py``'s job, run
once with the chosen setting. Beliefs use the default MCMC parameters and the seed derivation of
``real_eval.py`` (``stage_seed(seed, 0, "belief:<frame>")``).

    .venv/bin/python benchmarks/belief_calibration.py [--data ../shared/data] [--seed S]
                                                      [--scales 0.5,0.6,...] [--no-nested]
                                                      [--full-nested] [--model-card]

Writes benchmarks/results/belief_calibration.json.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict, replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from real_eval import (DEFAULT_DATA, KINDS, N_FOLDS, REPO, frame_row,  # noqa: E402
                       pipeline_config, shipped_real_settings)

SCALES = (0.5, 0.7, 0.8, 0.9, 1.0, 1.2, 1.5, 2.0)


def frame_sse(parts: list[dict]) -> dict[str, float]:
    """Sum of squared belief errors per frame (the pooled Brier is their sum / all pairs)."""
    return {f["frame"]: float(np.sum((f["belief"] - f["truth"]) ** 2)) for f in parts}


def choose(parts: dict[float, list[dict]]) -> tuple[float, dict[float, float]]:
    """The one-standard-error rule: the tau nearest 1 (the paper's chain) among those whose
    pooled belief Brier lies within one standard error of the lowest, the error being that of
    the Brier difference to the lowest with frames as the independent units (pairs of one frame
    share its segmentation and are not). Returns (tau, standard error per tau)."""
    curve = curve_of(parts)
    best = min(curve, key=lambda t: (curve[t], abs(t - 1.0)))
    n_pairs = sum(f["truth"].size for f in parts[best])
    ref = frame_sse(parts[best])
    se = {}
    for t in parts:
        d = np.array([v - ref[name] for name, v in frame_sse(parts[t]).items()])
        se[t] = float(np.sqrt(d.size * d.var(ddof=1)) / max(n_pairs, 1)) if d.size > 1 else 0.0
    ok = [t for t in parts if curve[t] - curve[best] <= se[t]]
    return min(ok, key=lambda t: (abs(t - 1.0), t)), se


def pooled_brier(parts: list[dict], key: str) -> float:
    y = np.concatenate([p["truth"] for p in parts]) if parts else np.zeros(0)
    p = np.concatenate([q[key] for q in parts]) if parts else np.zeros(0)
    return float(np.mean((p - y) ** 2)) if y.size else float("nan")


def by_kind(parts: list[dict], key: str) -> dict[str, float]:
    """Where the pooled Brier comes from (share of the pooled score per pair kind)."""
    y = np.concatenate([p["truth"] for p in parts])
    p = np.concatenate([q[key] for q in parts])
    kind = np.concatenate([q["kind"] for q in parts])
    return {name: float(np.sum((p[kind == k] - y[kind == k]) ** 2) / max(y.size, 1))
            for k, name in enumerate(KINDS)}


class Frames:
    """The learn frames segmented once, with their labels, pairs and frame folds."""

    def __init__(self, learn_dir: Path, cfg) -> None:
        from objcomp_replay.perception import segment_frame
        from objcomp_replay.sources.osd import load_osd_frame, osd_frame_names
        from objcomp_replay.evaluation.training_pairs import collect_real_pairs
        from objcomp_replay.perception.training import frame_folds

        self.names = tuple(osd_frame_names(learn_dir))
        test = [n for n in self.names if n.startswith("test")]
        if test:
            raise ValueError(f"{learn_dir} holds OSD test frames ({', '.join(test)}); "
                             "settings are chosen on learn frames only")
        self.data = collect_real_pairs(learn_dir, self.names, cfg)
        fold_of = frame_folds(self.data.scene, N_FOLDS)  # as real_eval.fold_models
        self.fold = np.array([fold_of.get(k, 0) for k in range(len(self.names))])
        self.frames = []
        for name in self.names:
            frame, labels = load_osd_frame(learn_dir, name)
            seg = segment_frame(frame.rgb, frame.depth, frame.K, None, cfg)
            self.frames.append((name, seg, labels))
        self.pair_fold = self.fold[self.data.scene]


def train_without(frames: Frames, folds: set[int], settings):
    """A pair model trained (recipe of the shipped one) on every learn frame outside ``folds``."""
    from objcomp_replay.perception.training import fit_pair_model, subset

    keep = ~np.isin(frames.pair_fold, sorted(folds))
    model, _ = fit_pair_model(subset(frames.data, keep), settings)
    return model


def score_frames(frames: Frames, which: np.ndarray, model, scales, params, seed: int, eps: float,
                 ) -> dict[float, list[dict]]:
    """Pairs (belief marginals at each tau, pair model, truth, kind) of frames ``which``, their
    pair probabilities from ``model``; also overlap F of the most likely composition."""
    from objcomp_replay.belief import estimate_belief
    from objcomp_replay.perception import apply_pair_model
    from objcomp_replay.seeding import stage_seed

    out: dict[float, list[dict]] = {t: [] for t in scales}
    for k in np.flatnonzero(which).tolist():
        name, seg, labels = frames.frames[k]
        percept = apply_pair_model(seg, model, eps)
        for t in scales:
            belief = estimate_belief(percept, [], params=replace(params, pair_logit_scale=t),
                                     seed=stage_seed(seed, 0, f"belief:{name}"))
            row, pairs = frame_row(percept, seg, belief, labels)
            out[t].append({"frame": name, "belief": pairs["belief"], "pair": pairs["pair"],
                           "truth": pairs["truth"], "kind": pairs["kind"],
                           "overlap_f": row["ml_overlap_f"], "n_objects": row["n_objects"]})
    return out


def curve_of(parts: dict[float, list[dict]]) -> dict[float, float]:
    return {t: pooled_brier(p, "belief") for t, p in parts.items()}


def model_card_entry(result: dict) -> dict:
    """The choice and its measurement as ``pair_model_real.meta.json`` keeps them."""
    sel = result["selection"]
    nested = result["nested"] or {}
    return {"pair_logit_scale": result["chosen"],
            "chosen_by": "benchmarks/belief_calibration.py", "data": result["data"],
            "frames": len(result["frames"]), "folds": result["folds"],
            "grouped_by": result["grouped_by"], "rule": result["rule"], "seed": result["seed"],
            "pooled_brier_out_of_fold": {
                "pair_model": sel["1.0"]["pair_brier"],
                "belief_by_tau": {t: r["belief_brier"] for t, r in sel.items()},
                "se_vs_best_by_tau": {t: r["se_vs_best"] for t, r in sel.items()}},
            "nested_cv": {k: nested[k] for k in ("belief_brier", "belief_brier_tau_1",
                                                 "pair_brier") if k in nested},
            "nested_cv_tau_per_fold": [f["tau"] for f in nested.get("folds", [])]}


def write_model_card(result: dict, meta_path: Path) -> None:
    """Merge the entry into the model's meta file (retraining rewrites that file without it,
    and tests/test_belief_tempering.py then asks for the choice to be made again)."""
    meta = json.loads(meta_path.read_text())
    meta["belief_calibration"] = model_card_entry(result)
    meta_path.write_text(json.dumps(meta, indent=2, sort_keys=True))  # as save_pair_model


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the shared data folder")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scales", default=",".join(str(s) for s in SCALES),
                    help="comma-separated tau grid (positive)")
    ap.add_argument("--no-nested", action="store_true", help="selection curve only")
    ap.add_argument("--full-nested", action="store_true",
                    help="inner pair models trained without the held-out fold too (20 more "
                         "models and four times the beliefs)")
    ap.add_argument("--out", type=Path,
                    default=REPO / "benchmarks" / "results" / "belief_calibration.json")
    ap.add_argument("--model-card", action="store_true",
                    help="also write the choice into datasets/models/pair_model_real.meta.json")
    args = ap.parse_args(argv)
    try:
        scales = tuple(sorted({float(s) for s in args.scales.split(",") if s}))
    except ValueError:
        scales = ()
    if not scales or min(scales) <= 0 or 1.0 not in scales:
        print("belief_calibration: error: --scales needs positive numbers including 1.0 "
              "(the baseline)", file=sys.stderr)
        return 2
    learn_dir = args.data / "osd-learn"
    if not learn_dir.is_dir():
        print(f"belief_calibration: error: {learn_dir} not found", file=sys.stderr)
        return 2
    import cv2

    from objcomp_replay.belief import MCMCParams
    from objcomp_replay.errors import ObjcompError

    cv2.setNumThreads(1)
    t0 = time.perf_counter()
    cfg = pipeline_config("new")
    settings = shipped_real_settings(cfg)
    params = MCMCParams()
    try:
        frames = Frames(learn_dir, cfg)
    except (ObjcompError, FileNotFoundError, ValueError) as exc:
        print(f"belief_calibration: error: {exc}", file=sys.stderr)
        return 2
    folds = sorted(set(frames.fold.tolist()))
    print(f"{len(frames.names)} learn frames, {len(frames.data.y)} labelled in-group pairs, "
          f"{len(folds)} folds by frame; tau grid {scales}", flush=True)

    # selection curve: each frame's pairs from the model trained without its fold
    outer = {k: train_without(frames, {k}, settings) for k in folds}
    sel: dict[float, list[dict]] = {t: [] for t in scales}
    for k in folds:
        part = score_frames(frames, frames.fold == k, outer[k], scales, params, args.seed, cfg.eps)
        for t in scales:
            sel[t] += part[t]
    curve = curve_of(sel)
    pair = pooled_brier(sel[1.0], "pair")
    chosen, se = choose(sel)
    print(f"\nselection curve (all {len(frames.names)} learn frames, out-of-fold pair models):")
    print(f"{'tau':>5} {'belief Brier':>12} {'+- SE':>6} {'pair Brier':>10} {'frames b<=p':>11} "
          f"{'overlap F':>9} {'direct b':>8} {'via others b':>12}")
    rows = {}
    for t in scales:
        per_frame_le = sum(float(np.mean((f["belief"] - f["truth"]) ** 2))
                           <= float(np.mean((f["pair"] - f["truth"]) ** 2)) + 1e-12
                           for f in sel[t] if f["truth"].size)
        kinds = by_kind(sel[t], "belief")
        rows[t] = {"belief_brier": curve[t], "se_vs_best": se[t], "pair_brier": pair,
                   "frames_belief_le_pair": int(per_frame_le),
                   "overlap_f": float(np.mean([f["overlap_f"] for f in sel[t]])),
                   "belief_brier_by_kind": kinds}
        print(f"{t:>5.2f} {curve[t]:>12.4f} {se[t]:>6.4f} {pair:>10.4f} {per_frame_le:>11d} "
              f"{rows[t]['overlap_f']:>9.3f} {kinds['direct']:>8.4f} {kinds['transitive']:>12.4f}"
              + ("   <- chosen" if t == chosen else ""))
    # scenes with more objects (the OSD test split has more than the learn split): the same
    # curve on the learn frames with 2 objects and with 3 or more, to see whether tau moves
    split = {}
    for label, keep in (("2 objects", lambda f: f["n_objects"] <= 2),
                        (">= 3 objects", lambda f: f["n_objects"] >= 3)):
        sub = {t: [f for f in sel[t] if keep(f)] for t in scales}
        split[label] = {"frames": len(sub[1.0]), "pair_brier": pooled_brier(sub[1.0], "pair"),
                        "belief_brier": {str(t): pooled_brier(sub[t], "belief") for t in scales}}
        print(f"{label} ({len(sub[1.0])} frames): pair {split[label]['pair_brier']:.4f}, belief "
              + ", ".join(f"{t}: {pooled_brier(sub[t], 'belief'):.4f}" for t in scales))
    per_frame = {t: {f["frame"]: {"belief_brier": float(np.mean((f["belief"] - f["truth"]) ** 2)),
                                  "pair_brier": float(np.mean((f["pair"] - f["truth"]) ** 2)),
                                  "n_pairs": int(f["truth"].size)}
                     for f in sel[t] if f["truth"].size} for t in scales}
    pair_kinds = by_kind(sel[1.0], "pair")
    print(f"pair model by kind: direct {pair_kinds['direct']:.4f}, via others "
          f"{pair_kinds['transitive']:.4f}, other groups {pair_kinds['cross_group']:.4f}")

    nested = None
    if not args.no_nested:
        fold_of_frame = dict(zip(frames.names, frames.fold.tolist()))
        held_parts: list[dict] = []
        base_parts: list[dict] = []
        per_fold = []
        for k in folds:
            inner: dict[float, list[dict]] = {t: [] for t in scales}
            for j in folds:
                if j == k:
                    continue
                if args.full_nested:  # fold j scored by a model that never saw fold k either
                    m = train_without(frames, {k, j}, settings)
                    part = score_frames(frames, frames.fold == j, m, scales, params, args.seed,
                                        cfg.eps)
                else:  # fold j's out-of-fold results of the selection curve
                    part = {t: [f for f in sel[t] if fold_of_frame[f["frame"]] == j]
                            for t in scales}
                for t in scales:
                    inner[t] += part[t]
            inner_curve = curve_of(inner)
            tau_k, _ = choose(inner)
            held_parts += [f for f in sel[tau_k] if fold_of_frame[f["frame"]] == k]
            base_parts += [f for f in sel[1.0] if fold_of_frame[f["frame"]] == k]
            per_fold.append({"fold": k, "tau": tau_k, "inner_curve": inner_curve})
            print(f"outer fold {k}: tau {tau_k} chosen on the other folds "
                  f"(inner Brier {inner_curve[tau_k]:.4f} vs {inner_curve[1.0]:.4f} at tau 1)",
                  flush=True)
        nested = {"inner_models": bool(args.full_nested),
                  "belief_brier": pooled_brier(held_parts, "belief"),
                  "belief_brier_tau_1": pooled_brier(base_parts, "belief"),
                  "pair_brier": pooled_brier(held_parts, "pair"), "folds": per_fold}
        print(f"nested CV (tau chosen without the held-out fold): belief Brier "
              f"{nested['belief_brier']:.4f} (tau 1: {nested['belief_brier_tau_1']:.4f}), "
              f"pair model {nested['pair_brier']:.4f}")

    print(f"\nchosen tau = {chosen}: belief Brier {curve[chosen]:.4f} vs pair model {pair:.4f} "
          f"(tau 1: {curve[1.0]:.4f})")
    result = {"data": "osd-learn", "frames": list(frames.names), "folds": N_FOLDS,
              "grouped_by": "frame", "seed": args.seed, "params": asdict(params),
              "scales": list(scales), "chosen": chosen, "rule": "one standard error (frames)",
              "selection": {str(t): r for t, r in rows.items()},
              "pair_brier_by_kind": pair_kinds, "by_objects": split, "nested": nested,
              "per_frame": {str(t): v for t, v in per_frame.items()},
              "seconds": time.perf_counter() - t0}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, default=float))
    if args.model_card:
        meta = cfg.surface_pair_model_path.with_name(cfg.surface_pair_model_path.stem + ".meta.json")
        write_model_card(json.loads(args.out.read_text()), meta)
        print(f"wrote the choice into {meta.name}")
    print(f"wrote {args.out.relative_to(REPO) if args.out.is_relative_to(REPO) else args.out} "
          f"in {result['seconds']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
