"""Perception quality and speed on held-out simulated scenes and on the real OSD Kinect frames.

Prints, per data set: mean patches per frame, patch purity (share of patches with >= 95% of their
pixels from one object), under-segmentation (share spanning two objects), pair-model ROC AUC, Brier
score and expected calibration error over all in-group pairs, and perceive() wall time at 640x480
on one thread. Sim frames (camera pose known) get colour-edge patches and the shipped
simulation-trained model, the OSD frames surface patches and the model trained on the OSD learn
split (``PerceptionConfig.segmenter="auto"``): four of the six frames in ``osd/`` (learn6, 20, 28,
36) are among that model's training frames, so the "osd" row is not a held-out figure for it;
benchmarks/real_eval.py has the held-out real figures (test frames, learn frames by
cross-validation). The held-out sim scenes are the last 10 of each suite, disjoint from training. JSON goes to
benchmarks/results/perception_eval.json.

    .venv/bin/python benchmarks/perception_eval.py [--sim-scenes 10] [--noise]
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # "on one core": before numpy/open3d start pools

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from objcomp_replay.perception import PerceptionConfig, apply_pair_model, segment_frame  # noqa: E402
from objcomp_replay.perception.metrics import (pair_labels, patch_truth,  # noqa: E402
                                               probability_quality, segmentation_quality)
from objcomp_replay.sources.osd import load_osd_frame, osd_frame_names  # noqa: E402
from objcomp_replay.perception.pipeline import get_pair_model  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TARGETS = {"sim": {"auc": 0.95, "purity": 0.95}, "osd": {"auc": 0.85, "purity": 0.90}}


def evaluate(frames, cfg: PerceptionConfig, per_frame: list | None = None) -> dict:
    """frames: iterable of (name, rgb, depth, K, T or None, gt, ignore_at_or_below).

    ``per_frame`` (if given) receives (name, model log-odds, labels) of each frame's usable pairs.
    """
    warm = np.zeros((48, 64), np.float32)
    segment_frame(np.zeros((48, 64, 3), np.uint8), warm, np.eye(3), np.eye(4), cfg)  # first-call costs
    n_patches, purity, under, ys, ps, times = [], [], [], [], [], []
    for name, rgb, depth, K, T, gt, ignore in frames:
        t = time.perf_counter()
        model = get_pair_model(cfg.pair_model_for(T is not None))
        seg = segment_frame(rgb, depth, K, T, cfg)
        pc = apply_pair_model(seg, model, cfg.eps)
        times.append(time.perf_counter() - t)
        truth = patch_truth(pc.patch_labels, gt, pc.n_patches, ignore)
        q = segmentation_quality(truth)
        n_patches.append(q["n_patches"])
        purity.append(q["purity"])
        under.append(q["under_segmentation"])
        y, ok = pair_labels(seg.pairs, truth)
        ys.append(y[ok])
        ps.append(pc.pair_prob[seg.pairs[ok, 0], seg.pairs[ok, 1]])
        if per_frame is not None:
            per_frame.append((name, model.raw(seg.features[ok]), y[ok]))
    pq = probability_quality(np.concatenate(ys), np.concatenate(ps))
    pur = np.nanmean(purity)
    return {"n_frames": len(times), "patches_per_frame": float(np.mean(n_patches)),
            "purity": float(pur), "under_segmentation": float(np.nanmean(under)), **pq,
            "perceive_s_median": float(np.median(times)), "perceive_s_max": float(np.max(times))}


def sim_frames(n_last: int, noise: bool):
    from objcomp_replay.sim import CameraConfig, SimWorld, load_scene, load_suite

    for suite in ("clearing-v1", "search-v1"):
        total = len(load_suite(suite))
        for idx in range(total - n_last, total):
            with SimWorld(load_scene(suite, idx), camera=CameraConfig(noise=noise), seed=0) as w:
                f = w.render()
            yield f"{suite}#{idx}", f.rgb, f.depth, f.K, f.T_world_camera, f.gt_body, -1


def osd_frames(folder: Path):
    for name in osd_frame_names(folder):
        f, gt = load_osd_frame(folder, name)
        yield name, f.rgb, f.depth, f.K, None, gt, 0  # label 1 (table) counts as an object


def recalibration_study(per_frame: list, cfg: PerceptionConfig) -> dict | None:
    """What a little real data would buy: Platt refitted on the OSD learn frames, scored on test.

    Not part of the shipped model (trained on simulation only); it separates the ranking gap
    (AUC, unchanged by any monotone map) from the calibration gap (Brier, ECE).
    """
    from sklearn.linear_model import LogisticRegression

    learn = [(r, y) for n, r, y in per_frame if n.startswith("learn")]
    test = [(r, y) for n, r, y in per_frame if n.startswith("test")]
    if not learn or not test:
        return None
    rl, yl = np.concatenate([r for r, _ in learn]), np.concatenate([y for _, y in learn])
    rt, yt = np.concatenate([r for r, _ in test]), np.concatenate([y for _, y in test])
    if yl.all() or not yl.any():
        return None
    lr = LogisticRegression(C=1e6).fit(rl[:, None], yl)
    model = get_pair_model(cfg.pair_model_for(False))
    shipped = 1.0 / (1.0 + np.exp(-(model.calib_a * rt + model.calib_b)))
    refit = lr.predict_proba(rt[:, None])[:, 1]
    clip = lambda p: np.clip(p, cfg.eps, 1 - cfg.eps)  # noqa: E731
    return {"learn_pairs": int(len(yl)), "test_pairs": int(len(yt)),
            "test_shipped": probability_quality(yt, clip(shipped)),
            "test_recalibrated_on_learn": probability_quality(yt, clip(refit))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-scenes", type=int, default=10, help="last N scenes of each suite")
    ap.add_argument("--noise", action="store_true", help="also evaluate noisy sim frames")
    ap.add_argument("--osd", type=Path, default=REPO.parent / "shared" / "data" / "osd")
    ap.add_argument("--model", type=Path, default=None,
                    help="pair model JSON for the sim frames (default: shipped)")
    ap.add_argument("--segmenter", default="auto", choices=("auto", "colour", "surface"),
                    help="colour: today's main pipeline on every frame (sim model throughout)")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    cfg = PerceptionConfig(segmenter=args.segmenter)
    if args.model is not None:
        cfg = PerceptionConfig(segmenter=args.segmenter, pair_model_path=args.model)
    results: dict = {"model": cfg.pair_model_path.name}
    results["sim"] = evaluate(sim_frames(args.sim_scenes, False), cfg)
    if args.noise:
        results["sim_noise"] = evaluate(sim_frames(args.sim_scenes, True), cfg)
    osd_pairs: list = []
    if args.osd.is_dir():
        results["osd"] = evaluate(osd_frames(args.osd), cfg, osd_pairs)
        results["osd_recalibration_study"] = recalibration_study(osd_pairs, cfg)
    else:
        print(f"OSD frames not found at {args.osd}: skipped")
    print(f"{'set':10s} {'frames':>6s} {'patches':>7s} {'purity':>7s} {'under':>6s} {'pairs':>6s} "
          f"{'AUC':>6s} {'Brier':>6s} {'ECE':>6s} {'t_med':>6s} {'t_max':>6s}")
    for key in ("sim", "sim_noise", "osd"):
        if key not in results:
            continue
        r = results[key]
        print(f"{key:10s} {r['n_frames']:6d} {r['patches_per_frame']:7.1f} {r['purity']:7.3f} "
              f"{r['under_segmentation']:6.3f} {r['n_pairs']:6d} {r['auc']:6.3f} {r['brier']:6.3f} "
              f"{r['ece']:6.3f} {r['perceive_s_median']:6.3f} {r['perceive_s_max']:6.3f}")
    verdict = {}
    for key, tgt in TARGETS.items():
        if key in results:
            r = results[key]
            verdict[key] = {m: {"target": v, "measured": r[m], "met": bool(r[m] >= v)}
                            for m, v in tgt.items()}
            verdict[key]["time_1s"] = {"target": 1.0, "measured": r["perceive_s_max"],
                                       "met": bool(r["perceive_s_max"] <= 1.0)}
            print(f"targets {key}: " + ", ".join(
                f"{m} {d['measured']:.3f} vs {d['target']} {'met' if d['met'] else 'NOT met'}"
                for m, d in verdict[key].items()))
    study = results.get("osd_recalibration_study")
    if study:
        a, b = study["test_shipped"], study["test_recalibrated_on_learn"]
        print(f"OSD test frames, sim-only model: Brier {a['brier']:.3f} ECE {a['ece']:.3f}; "
              f"Platt refitted on the OSD learn frames: Brier {b['brier']:.3f} ECE {b['ece']:.3f} "
              f"(AUC {a['auc']:.3f} either way)")
    results["targets"] = verdict
    out = REPO / "benchmarks" / "results" / "perception_eval.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(f"wrote {out.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
