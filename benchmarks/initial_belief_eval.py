"""The belief on the initial frames of the evaluation suites: uncertainty, graph recall, quality,
and hallucination against the hidden objects the suites record.

Per scene of ``clearing-v2`` and ``search-v2`` (world seed = scene index, as ``simulate --seed 0``
runs them; noise-free 640x480 frames with millimetre depth, as episodes record them), the first
frame is perceived and the belief estimated with the default MCMC parameters, twice: with the
paper's candidate graph (occluder-occluded pairs on, the default) and without them (the graph
before issue 11). Printed and written to benchmarks/results/initial_belief_eval.json:

- uncertainty (paper's example: most likely composition at 0.271): distinct compositions, the
  probability of the most likely one, the entropy of the composition distribution (nats);
- graph recall: share of truly same-object evaluated patch pairs that lie inside one candidate
  group (a pair split across groups can never be joined by the belief), groups, largest group;
- belief quality (evaluation.labels.score_belief): mass on the true composition, pairwise Brier
  of the same-object marginals, whether the most likely composition is the true one, seconds;
- search-v2 only, hallucination (graph on): per hypothesis, ``hidden_prob`` against whether a
  hidden object (the suite's annotation: < 10 % of its own pixels visible) lies behind it, i.e. at
  least HIDDEN_BEHIND_SHARE (sim.visibility) of the pixels it shows alone fall on the
  hypothesis's patches; AUC,
  Brier, base rate, and the rate weighted by hypothesis probability. The hidden P(red) is
  reported next to the share of fully red objects among the hidden ones.

    .venv/bin/python benchmarks/initial_belief_eval.py [--scenes N] [--first K]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from sklearn.metrics import roc_auc_score

from objcomp_replay.evaluation.labels import patch_truth, score_belief
from objcomp_replay.belief import MCMCParams, estimate_belief
from objcomp_replay.sim.sources import capture
from objcomp_replay.perception import perceive
from objcomp_replay.perception.candidates import groups_of
from objcomp_replay.perception.config import PerceptionConfig
from objcomp_replay.planning.manipulation.success import HistorySuccessModel
from objcomp_replay.seeding import stage_seed
from objcomp_replay.sim import CameraConfig, SimWorld, load_scene
from objcomp_replay.sim.visibility import HIDDEN_BEHIND_SHARE, hidden_behind, object_masks_alone

OUT = Path(__file__).resolve().parent / "results" / "initial_belief_eval.json"
PAPER_ML_PROB = 0.271


def _truth_labels(gt_body: np.ndarray) -> np.ndarray:
    """Ground-truth object labels with 0 = unlabelled, as evaluation.labels expects."""
    return np.where(gt_body >= 0, gt_body + 1, 0)


def graph_recall(truth_of: np.ndarray, groups: np.ndarray) -> float:
    """Share of same-object pairs of evaluated patches (truth >= 0) that share a group."""
    idx = np.flatnonzero(truth_of >= 0)
    t, g = truth_of[idx], groups[idx]
    same = t[:, None] == t[None, :]
    iu = np.triu_indices(idx.size, 1)
    pairs = same[iu]
    if not pairs.any():
        return float("nan")
    return float((g[:, None] == g[None, :])[iu][pairs].mean())


def hidden_truth(percept, belief, masks: dict[int, np.ndarray]) -> np.ndarray:
    """(H,) bool: a hidden object (its mask alone) lies behind hypothesis h."""
    behind = hidden_behind(percept.patch_labels, belief.hypotheses, masks)
    return np.array([k in behind for k in range(len(belief.hypotheses))], bool)


def scene_rows(suite: str, index: int) -> dict:
    spec = load_scene(suite, index)
    row: dict = {"suite": suite, "scene": index}
    with SimWorld(spec, camera=CameraConfig(), seed=index) as world:
        frame = capture(world)
        names = {info.name: b for b, info in world.objects.items()}
        hidden = [names[n] for n in (spec.annotation or {}).get("hidden", [])]
        masks = object_masks_alone(world, hidden) if suite.startswith("search") and hidden else {}
        workspace = world.workspace
        n_hidden_red = sum(world.objects[b].fully_red for b in hidden)
    gt = _truth_labels(frame.gt_body)
    for graph, on in (("paper", True), ("touching+common-occluder", False)):
        cfg = replace(PerceptionConfig(), occluder_occluded_candidates=on)
        t = time.perf_counter()
        pc = perceive(frame.rgb, frame.depth, frame.K, frame.T_world_camera, config=cfg)
        t_perceive = time.perf_counter() - t
        hall = on and suite.startswith("search")
        t = time.perf_counter()
        belief = estimate_belief(pc, [], success_model=HistorySuccessModel(), hallucinate=hall,
                                 workspace=workspace, params=MCMCParams(),
                                 seed=stage_seed(index, 0, "belief"))
        t_belief = time.perf_counter() - t
        truth = patch_truth(pc.patch_labels, gt, pc.n_patches)
        groups = groups_of(pc.n_patches, pc.edges)
        score = score_belief(belief, truth, groups=groups)
        sizes = np.bincount(groups) if groups.size else np.zeros(1, int)
        row[graph] = {
            "n_patches": pc.n_patches, "n_edges": int(len(pc.edges)), "n_groups": int(sizes.size),
            "largest_group": int(sizes.max()), "graph_recall": graph_recall(truth.object_of, groups),
            "n_compositions": int(belief.labels.shape[0]), "ml_prob": float(belief.weights.max()),
            "entropy": belief.entropy(), "true_mass": score.true_mass, "brier": score.brier,
            "ml_correct": bool(score.ml_correct), "perceive_s": t_perceive, "belief_s": t_belief,
        }
        if hall:
            y = hidden_truth(pc, belief, masks)
            row["hallucination"] = {"hidden_prob": belief.hidden_prob.tolist(), "truth": y.tolist(),
                                    "hyp_prob": belief.hypothesis_prob.tolist(),
                                    "hidden_p_red": float(belief.hidden_p_red),
                                    "n_hidden": len(hidden), "n_hidden_fully_red": int(n_hidden_red)}
    return row


def _summary(rows: list[dict], graph: str) -> dict:
    def col(k):
        return np.array([r[graph][k] for r in rows], dtype=np.float64)
    return {k: float(np.nanmean(col(k))) for k in
            ("n_patches", "n_groups", "largest_group", "graph_recall", "n_compositions", "ml_prob",
             "entropy", "true_mass", "brier", "ml_correct", "belief_s")} | {
        "ml_prob_median": float(np.median(col("ml_prob")))}


def _hallucination_summary(rows: list[dict]) -> dict:
    h = [r["hallucination"] for r in rows if "hallucination" in r]
    p = np.concatenate([np.array(x["hidden_prob"]) for x in h]) if h else np.zeros(0)
    y = np.concatenate([np.array(x["truth"], bool) for x in h]) if h else np.zeros(0, bool)
    w = np.concatenate([np.array(x["hyp_prob"]) for x in h]) if h else np.zeros(0)
    auc = float(roc_auc_score(y, p)) if 0 < y.sum() < y.size else float("nan")
    auc_w = float(roc_auc_score(y, p, sample_weight=w)) if 0 < y.sum() < y.size else float("nan")
    n_hidden = sum(x["n_hidden"] for x in h)
    nan = float("nan")
    return {"n_hypotheses": int(y.size), "positives": int(y.sum()),
            "base_rate": float(y.mean()) if y.size else nan, "auc": auc, "auc_weighted": auc_w,
            "brier": float(np.mean((p - y) ** 2)) if y.size else nan,
            "brier_weighted": float(np.sum(w * (p - y) ** 2) / w.sum()) if y.size else float("nan"),
            "mean_hidden_prob_pos": float(p[y].mean()) if y.any() else float("nan"),
            "mean_hidden_prob_neg": float(p[~y].mean()) if (~y).any() else float("nan"),
            "mean_hidden_p_red": float(np.mean([x["hidden_p_red"] for x in h])) if h else float("nan"),
            "hidden_fully_red_share": (sum(x["n_hidden_fully_red"] for x in h) / n_hidden
                                       if n_hidden else float("nan"))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=30)
    ap.add_argument("--first", type=int, default=0)
    args = ap.parse_args()
    t0 = time.perf_counter()
    result: dict = {"scenes": args.scenes, "first": args.first, "paper_ml_prob": PAPER_ML_PROB,
                    "hidden_behind_share": HIDDEN_BEHIND_SHARE}
    for suite in ("clearing-v2", "search-v2"):
        rows = [scene_rows(suite, i) for i in range(args.first, args.first + args.scenes)]
        summ = {g: _summary(rows, g) for g in ("paper", "touching+common-occluder")}
        result[suite] = {"summary": summ, "rows": rows}
        print(f"{suite}: scenes {args.first}..{args.first + args.scenes - 1}")
        for g, s in summ.items():
            print(f"  graph {g:26s} compositions {s['n_compositions']:7.1f}  P(most likely) mean "
                  f"{s['ml_prob']:.3f} median {s['ml_prob_median']:.3f} (paper's example "
                  f"{PAPER_ML_PROB})  entropy {s['entropy']:.2f}")
            print(f"  {'':32s} recall {s['graph_recall']:.3f}  groups {s['n_groups']:.1f} (largest "
                  f"{s['largest_group']:.1f} patches)  true mass {s['true_mass']:.3f}  Brier "
                  f"{s['brier']:.3f}  ML correct {s['ml_correct']:.2f}  belief {s['belief_s']:.2f} s")
        if suite.startswith("search"):
            hs = _hallucination_summary(rows)
            result[suite]["hallucination"] = hs
            print(f"  hallucination vs hidden objects: {hs['positives']}/{hs['n_hypotheses']} "
                  f"hypotheses hide one; AUC {hs['auc']:.3f} (weighted {hs['auc_weighted']:.3f}), "
                  f"Brier {hs['brier']:.3f} (weighted {hs['brier_weighted']:.3f}); mean hidden_prob "
                  f"{hs['mean_hidden_prob_pos']:.3f} behind vs {hs['mean_hidden_prob_neg']:.3f} not; "
                  f"hidden P(red) {hs['mean_hidden_p_red']:.3f} vs fully red share of hidden "
                  f"objects {hs['hidden_fully_red_share']:.3f}")
    print(f"({time.perf_counter() - t0:.0f} s)")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
