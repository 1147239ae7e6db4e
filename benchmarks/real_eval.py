"""The belief against real ground truth: OSD Kinect frames and the bags' label topic.

The paper's thesis, measured on real data: the distribution over compositions should be better
calibrated than its best single segmentation. Every patch gets the ground-truth object covering
most of its pixels; per frame and overall we report the probability mass the belief puts on the
true composition, the Brier score of its pairwise same-object marginals, and the same two figures
for the single most likely composition taken as certain (mass 1 if right, else 0). The pair
model's own P(c_ij = 1) as pairwise predictions is the baseline the MCMC must not lose against.

    .venv/bin/python benchmarks/real_eval.py [--quick] [--seed S] [--data ../shared/data]
                                             [--episode IMPORTED.mcap ...]

Writes benchmarks/results/real_eval.json.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = Path(os.environ.get("OBJCOMP_SHARED_DATA", REPO.parent / "shared" / "data"))
BAGS = ("osd_rgbd_2frames.bag", "osd_rgbd_2frames_ros2")
BAG_FRAMES = ("learn6", "test42")
BAG_TOPICS = dict(rgb="/camera/rgb/image_raw", depth="/camera/depth_registered/image_raw",
                  info="/camera/rgb/camera_info", labels="/ground_truth/instance_labels")


def labelled_frames(data: Path) -> list[tuple[str, str, object, np.ndarray]]:
    """(source, name, Frame, labels) of every OSD PNG frame and every frame of both bags."""
    from objcomp_replay.bags import FrameTopics, read_frames
    from objcomp_replay.perception.osd import load_osd_frame, osd_frame_names

    out = []
    for name in osd_frame_names(data / "osd"):
        frame, labels = load_osd_frame(data / "osd", name)
        out.append(("osd", name, frame, labels))
    for bag in BAGS:
        for bf, name in zip(read_frames(data / "rosbags" / bag, FrameTopics(**BAG_TOPICS)),
                            BAG_FRAMES):
            out.append((f"bag:{'ros1' if bag.endswith('.bag') else 'ros2'}", name, bf.frame,
                        bf.labels))
    return out


def pair_model_brier(pair_prob: np.ndarray, truth) -> float:
    """Brier score of the pair model's raw P(c_ij = 1) taken as same-object predictions."""
    idx = truth.evaluated
    if idx.size < 2:
        return float("nan")
    iu = np.triu_indices(idx.size, k=1)
    t = truth.object_of[idx]
    same = (t[:, None] == t[None, :]).astype(float)[iu]
    return float(np.mean((pair_prob[np.ix_(idx, idx)][iu] - same) ** 2))


def graph_recall(groups: np.ndarray, truth) -> float:
    """Share of truly same-object patch pairs that perception put in one group (the belief can
    only join patches of one group, so this bounds what the MCMC can get right)."""
    idx = truth.evaluated
    iu = np.triu_indices(idx.size, k=1)
    t = truth.object_of[idx]
    same = (t[:, None] == t[None, :])[iu]
    g = groups[idx]
    together = (g[:, None] == g[None, :])[iu]
    return float(together[same].mean()) if same.any() else float("nan")


class Collector:
    """Scores of every frame plus all evaluated pairs, pooled for the reliability tables."""

    def __init__(self) -> None:
        self.rows: list[dict] = []
        self.pairs: dict[str, list[np.ndarray]] = {"belief": [], "ml": [], "pair_model": [],
                                                   "truth": []}

    def add(self, source: str, name: str, percept, belief, labels: np.ndarray,
            timings: dict[str, float]) -> None:
        from objcomp_replay.bags import patch_truth, score_belief
        from objcomp_replay.bags.ground_truth import evaluated_pairs

        truth = patch_truth(percept.patch_labels, labels, percept.n_patches)
        sizes = np.array([p.n_pixels for p in percept.patches], dtype=np.float64)
        score = score_belief(belief, truth, sizes, groups=percept.groups)
        marg, ml, same = evaluated_pairs(belief, truth)
        idx = truth.evaluated
        iu = np.triu_indices(idx.size, k=1)
        for key, val in (("belief", marg), ("ml", ml), ("truth", same),
                         ("pair_model", percept.pair_prob[np.ix_(idx, idx)][iu])):
            self.pairs[key].append(val)
        self.rows.append({"source": source, "frame": name, **score.as_dict(),
                          "pair_model_brier": pair_model_brier(percept.pair_prob, truth),
                          "graph_recall": graph_recall(percept.groups, truth),
                          "cftp_coalesced": bool(belief.stats.get("cftp_coalesced", False)),
                          **timings})

    def calibration(self) -> dict:
        from objcomp_replay.bags.ground_truth import reliability

        pooled = {k: np.concatenate(v) if v else np.zeros(0) for k, v in self.pairs.items()}
        out = {}
        for key in ("belief", "ml", "pair_model"):
            table, ece = reliability(pooled[key], pooled["truth"])
            out[key] = {"ece": ece, "bins": table}
        return out


def evaluate(data: Path, seed: int, quick: bool, collector: Collector) -> dict:
    """Perceive and believe on every labelled frame (no history: a first look at each scene)."""
    from objcomp_replay.belief import MCMCParams, estimate_belief
    from objcomp_replay.perception import perceive
    from objcomp_replay.seeding import stage_seed

    params = MCMCParams(n_samples=500, n_ess=50, n_start=20) if quick else MCMCParams()
    for source, name, frame, labels in labelled_frames(data):
        t0 = time.perf_counter()
        percept = perceive(frame.rgb, frame.depth, frame.K, frame.T_world_camera)
        t1 = time.perf_counter()
        # seeded by frame name, not position: the same frame from the PNGs and both bags gets the
        # same seed, so any difference between sources comes from the data alone
        belief = estimate_belief(percept, [], params=params,
                                 seed=stage_seed(seed, 0, f"belief:{name}"))
        t2 = time.perf_counter()
        collector.add(source, name, percept, belief, labels,
                      {"perceive_s": t1 - t0, "belief_s": t2 - t1})
    return {"params": asdict(params), "seed": seed, "quick": quick}


def evaluate_episodes(paths: list[Path], collector: Collector) -> None:
    """Score the recorded beliefs of episodes imported with ``--labels`` (gt_body per frame)."""
    from objcomp_replay.replay.reader import EpisodeReader

    for path in paths:
        for rec in EpisodeReader(path).steps():
            if rec.frame.gt_body is None:
                continue
            labels = np.where(rec.frame.gt_body > 0, rec.frame.gt_body, 0)
            collector.add(f"mcap:{path.stem}", f"step{rec.step}", rec.percept, rec.belief,
                          labels, {"perceive_s": rec.timings.get("perceive", 0.0),
                                   "belief_s": rec.timings.get("belief", 0.0)})


def overall(rows: list[dict]) -> dict:
    """Means over frames, and Brier scores pooled over all evaluated pairs of all frames."""
    def mean(key: str) -> float:
        vals = np.array([r[key] for r in rows], dtype=np.float64)
        vals = vals[np.isfinite(vals)]
        return float(vals.mean()) if vals.size else float("nan")

    def pooled(key: str) -> float:
        num = sum(r[key] * r["n_pairs"] for r in rows if r["n_pairs"])
        den = sum(r["n_pairs"] for r in rows)
        return float(num / den) if den else float("nan")

    return {"frames": len(rows), "true_mass_mean": mean("true_mass"),
            "ml_correct_rate": float(np.mean([r["ml_correct"] for r in rows])),
            "ml_weight_mean": mean("ml_weight"),
            "brier_mean": mean("brier"), "ml_brier_mean": mean("ml_brier"),
            "pair_model_brier_mean": mean("pair_model_brier"),
            "graph_recall_mean": mean("graph_recall"),
            "group_true_mass_mean": mean("group_true_mass"),
            "group_ml_correct_mean": mean("group_ml_correct"),
            "brier_pooled": pooled("brier"), "ml_brier_pooled": pooled("ml_brier"),
            "pair_model_brier_pooled": pooled("pair_model_brier"),
            "ml_over_belief_brier_ratio": pooled("ml_brier") / pooled("brier")
            if pooled("brier") > 0 else float("nan")}


def print_calibration(calibration: dict) -> None:
    """Expected calibration error of each pairwise predictor, and the belief's reliability bins."""
    print("pairwise calibration (ECE, lower is better): " + ", ".join(
        f"{k.replace('_', ' ')} {v['ece']:.4f}" for k, v in calibration.items()))
    print("belief reliability: " + "  ".join(
        f"[{b['lo']:.1f},{b['hi']:.1f}) n={b['n']} p={b['mean_pred']:.2f} obs={b['freq']:.2f}"
        for b in calibration["belief"]["bins"]))


def print_table(rows: list[dict], summary: dict) -> None:
    head = (f"{'source':<9} {'frame':<8} {'patch':>5} {'eval':>4} {'obj':>3} {'comps':>6} "
            f"{'P(true)':>8} {'grp':>3} {'P(grp)':>6} {'ML grp':>6} {'Brier':>7} {'ML ok':>5} "
            f"{'P(ML)':>6} {'ML Brier':>8} "
            f"{'pair Brier':>10} {'grp rec':>7} {'purity':>6} {'time s':>6}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['source']:<9} {r['frame']:<8} {r['n_patches']:>5} {r['n_evaluated']:>4} "
              f"{r['n_objects']:>3} {r['n_compositions']:>6} {r['true_mass']:>8.4f} {r['n_groups']:>3} "
              f"{r['group_true_mass']:>6.3f} {r['group_ml_correct']:>6.2f} "
              f"{r['brier']:>7.4f} {'yes' if r['ml_correct'] else 'no':>5} {r['ml_weight']:>6.3f} "
              f"{r['ml_brier']:>8.4f} {r['pair_model_brier']:>10.4f} {r['graph_recall']:>7.3f} "
              f"{r['mean_purity']:>6.3f} "
              f"{r['perceive_s'] + r['belief_s']:>6.2f}")
    s = summary
    print("-" * len(head))
    print(f"overall ({s['frames']} frames): mass on the true composition {s['true_mass_mean']:.4f} "
          f"(mean) vs most likely composition right in {s['ml_correct_rate']:.0%} of frames "
          f"(its own claimed probability {s['ml_weight_mean']:.4f})")
    print(f"Brier of pairwise same-object marginals: belief {s['brier_pooled']:.4f}, most likely "
          f"composition {s['ml_brier_pooled']:.4f}, pair model alone "
          f"{s['pair_model_brier_pooled']:.4f} (pooled over pairs); ML / belief = "
          f"{s['ml_over_belief_brier_ratio']:.2f}x")
    print(f"per group: mass on the true composition {s['group_true_mass_mean']:.3f} (mean) vs "
          f"most likely composition right in {s['group_ml_correct_mean']:.1%} of groups")
    print(f"same-object pairs that perception put in one group: {s['graph_recall_mean']:.1%} "
          "(mean); patch purity and this bound what the belief can get right")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="the shared data folder")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="smaller MCMC settings (smoke run)")
    ap.add_argument("--episode", type=Path, action="append", default=[],
                    help="also score the recorded beliefs of an episode imported with --labels")
    ap.add_argument("--out", type=Path, default=REPO / "benchmarks" / "results" / "real_eval.json")
    args = ap.parse_args(argv)
    if not (args.data / "osd").is_dir() or not (args.data / "rosbags").is_dir():
        print(f"real_eval: error: shared data not found under {args.data} (needs osd/ and "
              "rosbags/)", file=sys.stderr)
        return 2
    from objcomp_replay.errors import ObjcompError

    t = time.perf_counter()
    collector = Collector()
    try:
        result = evaluate(args.data, args.seed, args.quick, collector)
        evaluate_episodes(args.episode, collector)
    except (ObjcompError, FileNotFoundError) as exc:
        print(f"real_eval: error: {exc}", file=sys.stderr)
        return 2
    result["rows"] = collector.rows
    result["calibration"] = collector.calibration()
    result["overall"] = overall(result["rows"])
    result["seconds"] = time.perf_counter() - t
    print_table(result["rows"], result["overall"])
    print_calibration(result["calibration"])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, default=float))
    print(f"wrote {args.out.relative_to(REPO) if args.out.is_relative_to(REPO) else args.out} "
          f"in {result['seconds']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
