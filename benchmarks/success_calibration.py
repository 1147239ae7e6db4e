"""The planner's grasp-success model against the physics it is evaluated in (issue 23 item 5).

Two sources of executed grasps, TRAINING suites only (the script refuses ``*-v2``):

- ``episode``: every executed grasp of the simulated recordings in the given folders (the grasps
  a method chose, e.g. ``clearing_mechanism.py run`` or ``objcomp-replay simulate --suite
  search-v1``);
- ``trial`` (``trials``): on a training scene's first frame, perceived and believed as an
  episode's step 0, every feasible unblocked grasp of the planner's action set executed from the
  same physical state. Not chosen by a method, so parts and merges the belief holds unlikely are
  measured as often as the action set holds them.

Each grasp's outcome (an object left the table) is set against three predictions of the §5 model
(``planning.manipulation.success``: quality x 0.95 e^(-1.5 occlusion), 0 when infeasible):

- ``planned``: the clearing method's own value (there the value of an off-table move is its
  success probability; Best segmentation's under its one composition, Maximum utility's averaged
  over the belief); not defined for search;
- ``hypothesis``: the model on the grasped hypothesis taken as an object, as the planner sees it;
- ``truth``: the same model told the truth, i.e. applied to the true object(s) under the grasped
  patches (majority ground-truth object of each patch): the best over those objects of grasp
  quality on the object's visible patches x the occlusion factor of the object, times the grasp's
  feasibility as the planner judged it. This is what the planner's ``success[k, x]`` is when x is
  the true object, so it is the number whose calibration decides whether the model is right.

Grasps are picked and classed by ``grasp_truth_eval.executed_grasps`` (``object`` = exactly one
true object's patches, ``part`` = some of one object's, ``merged`` = patches of several) and
binned by the grasped hypothesis's occlusion. ``report`` writes the calibration table (n per cell,
Wilson 95 % intervals), Brier scores of model variants (quality^gamma, occlusion decay), their
leave-one-scene-out cross-validation, and the reliability figure:

    python benchmarks/success_calibration.py trials T.jsonl --suite search-v1 --scenes 30
    python benchmarks/success_calibration.py episodes E.jsonl DIR [DIR ...]
    python benchmarks/success_calibration.py report --rows E.jsonl T.jsonl \
        --md docs/success-calibration-table.md --png docs/images/success-reliability.png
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
from grasp_truth_eval import executed_grasps, grasp_class  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "success_calibration.json"
OCC_BINS = (0.0, 0.1, 0.3, 1.0001)  # occlusion of the grasped hypothesis
OCC_LABELS = ("occ<0.1", "0.1-0.3", ">=0.3")


def truth_prediction(percept, k: int, object_of: np.ndarray, table, config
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
        pts = percept.points_of(patches)
        if pts.shape[0] < 3:
            continue
        target = top_down_grasp(pts, patches, cell=config.cell)
        q = grasp_quality(geo.grasp, target, line_tolerance=config.line_tolerance)
        occ = hypothesis_occlusion(percept, patches)
        pred = float(success_probability(q, occ, config.success()))
        if pred > best:
            best, best_q, best_occ = pred, float(q), float(occ)
    return (max(best, 0.0) if ok else 0.0), best_q, best_occ, ok


def rows_of(path: Path) -> list[dict]:
    from objcomp_replay.episode.step import planner_config
    from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table

    rows = []
    for g in executed_grasps(path):
        config, rec, k = g.config, g.rec, g.target
        if config.suite.endswith("-v2"):
            raise SystemExit(f"{path}: {config.suite} is an evaluation suite; calibrate on "
                             "training suites only")
        assert rec.outcome is not None  # executed_grasps keeps executed steps only
        planner = planner_config(config)
        table = build_hypothesis_table(rec.percept, rec.belief, list(rec.history), planner)
        planned = float(rec.decision.value) if config.task == "clearing" else float("nan")
        rows.append({"episode": path.stem, "source": "episode", "suite": config.suite, "task": config.task,
                     "scene": f"{config.suite}/{config.scene_index}",
                     "noise": config.camera_noise, "method": config.method, "step": rec.step,
                     "class": g.grasp_class,
                     "occlusion": float(table.occlusion[k]),
                     "planned": planned,
                     # the model on the grasped hypothesis as the planner saw it (as an object)
                     "hypothesis": float(table.root_success()[k, k]),
                     "hyp_prob": float(rec.belief.hypothesis_prob[k]),
                     **dict(zip(("truth", "truth_quality", "truth_occlusion", "feasible"),
                                truth_prediction(rec.percept, k, g.object_of, table, planner))),
                     "success": bool(rec.outcome.success),
                     "n_lifted": len(rec.outcome.lifted_bodies)})
    return rows


def trial_rows(suite: str, scene: int, *, camera_noise: bool = False, seed: int = 0,
               max_trials: int | None = None) -> list[dict]:
    """Grasp trials: every grasp of the planner's action set on a training scene's first frame,
    each executed in the physics from the same state (``SimWorld`` branch).

    The frame is perceived and the belief estimated as an episode's step 0 does (the episode's
    config, seeds and pair model, no hallucination); every hypothesis of the belief with a
    feasible, unblocked grasp is one trial, lifted off the table. Unlike the episodes' grasps,
    these are not chosen by a method: they are the grasps a method *could* choose, so parts and
    merges the belief holds unlikely are measured as often as they occur in the action set.
    ``max_trials``: at most this many, the most probable hypotheses first."""
    from objcomp_replay.evaluation.labels import patch_truth
    from objcomp_replay.sim.runner import make_config
    from objcomp_replay.episode.step import (estimate_step_belief, mcmc_params, perceive_frame,
                                             planner_config, step_seeds, step_workspace)
    from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table
    from objcomp_replay.sim import CameraConfig, SimWorld, load_scene
    from objcomp_replay.sim.sources import capture

    if suite.endswith("-v2"):
        raise SystemExit(f"{suite} is an evaluation suite; calibrate on training suites only")
    task = "search" if suite.startswith("search") else "clearing"
    config = make_config(task, "max-utility", scene, seed, suite=suite, camera_noise=camera_noise)
    planner = planner_config(config)
    world = SimWorld(load_scene(suite, scene),
                     camera=CameraConfig(width=config.width, height=config.height,
                                         noise=camera_noise), seed=seed)
    rows: list[dict] = []
    try:
        frame = capture(world)
        if frame.gt_body is None:
            raise SystemExit("grasp trials need frames with ground truth (sim)")
        percept, _ = perceive_frame(frame, config)
        if percept.n_patches == 0:
            return rows
        belief = estimate_step_belief(percept, [], hallucinate=False,
                                      workspace=step_workspace(config, percept),
                                      params=mcmc_params(config),
                                      seed=step_seeds(config, 0)["belief"],
                                      success=planner.success())
        table = build_hypothesis_table(percept, belief, [], planner)
        gt = np.where(frame.gt_body >= 0, frame.gt_body + 1, 0)
        object_of = patch_truth(percept.patch_labels, gt, percept.n_patches).object_of
        ok = table.feasible & ~table.blockers.any(axis=1) & ~table.repeat
        order = [int(k) for k in np.argsort(-np.asarray(belief.hypothesis_prob), kind="stable")
                 if ok[k] and table.geometry[k] is not None]
        branch = world.save_branch()
        root = table.root_success()
        for k in order[:max_trials]:
            geo = table.geometry[k]
            assert geo is not None
            world.restore_branch(branch)
            ex = world.execute_grasp(np.asarray(geo.grasp.position).tolist(), geo.grasp.yaw,
                                     geo.grasp.opening, "off_table")
            rows.append({"episode": f"trial_{suite}_{scene:03d}{'_noise' if camera_noise else ''}",
                         "source": "trial", "suite": suite, "task": task,
                         "scene": f"{suite}/{scene}", "noise": camera_noise, "method": "trial",
                         "step": 0, "class": grasp_class(tuple(belief.hypotheses[k]), object_of),
                         "occlusion": float(table.occlusion[k]), "planned": float("nan"),
                         "hypothesis": float(root[k, k]),
                         "hyp_prob": float(belief.hypothesis_prob[k]),
                         **dict(zip(("truth", "truth_quality", "truth_occlusion", "feasible"),
                                    truth_prediction(percept, k, object_of, table, planner))),
                         "success": bool(ex.success), "n_lifted": len(ex.lifted_bodies)})
    finally:
        world.close()
    return rows


def cell(t: pd.DataFrame) -> dict:
    n, k = len(t), int(t["success"].sum())
    lo, hi = wilson(k, n)
    return {"n": n, "realised": k / n if n else float("nan"), "lo": lo, "hi": hi,
            "planned": float(t["planned"].mean()), "hypothesis": float(t["hypothesis"].mean()),
            "truth": float(t["truth"].mean())}


def _num(v: float) -> str:
    return "–" if np.isnan(v) else f"{v:.2f}"


def table_md(t: pd.DataFrame) -> str:
    """Class x occlusion bin: n, realised rate with its Wilson interval, and the mean of three
    predictions (the clearing method's own value, the model on the grasped hypothesis as an
    object, the model told the true object)."""
    lines = ["| grasp class | occlusion | n | realised success (95 % Wilson) | method's value "
             "(clearing) | model, grasped hypothesis | model, told the truth |",
             "|---|---|---:|---|---:|---:|---:|"]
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
                         f"[{c['lo']:.2f}, {c['hi']:.2f}] | {_num(c['planned'])} | "
                         f"{c['hypothesis']:.2f} | {c['truth']:.2f} |")
    c = cell(t)
    lines.append(f"| all | all | {c['n']} | {c['realised']:.2f} [{c['lo']:.2f}, {c['hi']:.2f}] | "
                 f"{_num(c['planned'])} | {c['hypothesis']:.2f} | {c['truth']:.2f} |")
    return "\n".join(lines)


GAMMAS = tuple(round(0.05 * i, 2) for i in range(1, 21))  # quality exponent grid, (0, 1]: 0 is no model (0 ** 0 = 1)
DECAYS = tuple(round(0.25 * i, 2) for i in range(13))  # occlusion decay grid, 0 .. 3


def variant(t: pd.DataFrame, gamma: float, decay: float, p_max: float = 0.95) -> np.ndarray:
    """The truth-told prediction of a model variant: feasible x p_max x q^gamma x e^(-decay occ).

    gamma = 1, decay = 1.5 is the model; gamma < 1 forgives a grasp that fits the true object
    badly (a part of it, or several objects), gamma = 0 ignores the fit, as a rigid object lifted
    by any part of it would."""
    ok = t["feasible"].to_numpy(dtype=bool)
    q = np.clip(t["truth_quality"].to_numpy(dtype=np.float64), 0.0, 1.0)
    occ = np.clip(t["truth_occlusion"].to_numpy(dtype=np.float64), 0.0, 1.0)
    return ok * p_max * q ** gamma * np.exp(-decay * occ)


def brier(pred: np.ndarray, y: np.ndarray) -> float:
    return float(np.mean((pred - y) ** 2)) if len(y) else float("nan")


def candidates_md(t: pd.DataFrame) -> str:
    """Brier score (lower is better) of the truth-told model and of variants, per class."""
    y = t["success"].to_numpy(dtype=np.float64)
    classes = [c for c in ("object", "part", "merged") if (t["class"] == c).any()]
    lines = ["| quality exponent γ | occlusion decay | Brier, all (n=" + f"{len(t)})" + " | " +
             " | ".join(f"Brier, {c} (n={int((t['class'] == c).sum())})" for c in classes) + " |",
             "|---:|---:|---:|" + "---:|" * len(classes)]
    for gamma, decay in ((1.0, 1.5), (0.5, 1.5), (0.25, 1.5), (0.0, 1.5), (1.0, 0.0),
                         (1.0, 3.0)):
        pred = variant(t, gamma, decay)
        cells = [f"{brier(pred, y):.3f}"]
        for c in classes:
            m = (t["class"] == c).to_numpy()
            cells.append(f"{brier(pred[m], y[m]):.3f}")
        lines.append(f"| {gamma:g} | {decay:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def quality_md(t: pd.DataFrame, gamma: float) -> str:
    """The form's check: realised success per bin of the truth-told quality (feasible grasps),
    against the model (gamma 1) and the variant gamma, both at decay 1.5."""
    ok = t[t["feasible"].astype(bool)]
    edges = (0.0, 1e-9, 0.25, 0.5, 0.75, 1.0 - 1e-9, 1.0 + 1e-9)
    names = ("0", "(0, 0.25)", "[0.25, 0.5)", "[0.5, 0.75)", "[0.75, 1)", "1")
    lines = ["| quality on the true object | n | realised (95 % Wilson) | model γ=1 | "
             f"γ={gamma:g} |", "|---|---:|---|---:|---:|"]
    q = ok["truth_quality"].to_numpy(dtype=np.float64)
    for lo, hi, name in zip(edges[:-1], edges[1:], names):
        s = ok[(q >= lo) & (q < hi)]
        if s.empty:
            continue
        c = cell(s)
        lines.append(f"| {name} | {c['n']} | {c['realised']:.2f} [{c['lo']:.2f}, {c['hi']:.2f}] "
                     f"| {variant(s, 1.0, 1.5).mean():.2f} | {variant(s, gamma, 1.5).mean():.2f} |")
    return "\n".join(lines)


def fit(t: pd.DataFrame, gammas=GAMMAS, decays=DECAYS) -> tuple[float, float]:
    """The (gamma, decay) of the grids with the lowest Brier score on ``t`` (ties: the model's
    side, larger gamma then decay nearer 1.5)."""
    y = t["success"].to_numpy(dtype=np.float64)
    best = min(((brier(variant(t, g, d), y), -g, abs(d - 1.5), g, d)
                for g in gammas for d in decays))
    return best[3], best[4]


def cross_validate(t: pd.DataFrame) -> dict:
    """Leave-one-scene-out: each scene's grasps are predicted by the variant fitted on all other
    scenes. Four fits: nothing (the model), gamma only, decay only, both; held-out Brier per
    class and which values the folds chose."""
    y = t["success"].to_numpy(dtype=np.float64)
    scenes = sorted(t["scene"].unique())
    fits = {"model (γ=1, decay=1.5)": ((1.0,), (1.5,)), "γ fitted": (GAMMAS, (1.5,)),
            "decay fitted": ((1.0,), DECAYS), "both fitted": (GAMMAS, DECAYS)}
    out = {}
    for name, (gs, ds) in fits.items():
        pred = np.empty(len(t))
        chosen = []
        for sc in scenes:
            test = (t["scene"] == sc).to_numpy()
            g, d = fit(t[~test], gs, ds)
            pred[test] = variant(t[test], g, d)
            chosen.append((g, d))
        per = {c: brier(pred[(t["class"] == c).to_numpy()], y[(t["class"] == c).to_numpy()])
               for c in ("object", "part", "merged")}
        out[name] = {"brier": brier(pred, y), **per, "full_fit": fit(t, gs, ds),
                     "chosen": pd.Series([f"{g:g}/{d:g}" for g, d in chosen]).value_counts()
                     .to_dict()}
    return out


def cv_md(cv: dict, n_scenes: int) -> str:
    lines = [f"| fit (leave one of {n_scenes} scenes out) | held-out Brier, all | object | part |"
             " merged | fitted on all scenes (γ / decay) | folds' choices (γ/decay: folds) |",
             "|---|---:|---:|---:|---:|---|---|"]
    for name, r in cv.items():
        ch = ", ".join(f"{k}: {v}" for k, v in r["chosen"].items())
        lines.append(f"| {name} | {r['brier']:.4f} | {r['object']:.3f} | {r['part']:.3f} | "
                     f"{r['merged']:.3f} | {r['full_fit'][0]:g} / {r['full_fit'][1]:g} | {ch} |")
    return "\n".join(lines)


def reliability(t: pd.DataFrame, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), sharey=True)
    edges = np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0001])
    colours = {"object": "tab:green", "part": "tab:orange", "merged": "tab:red",
               "unlabelled": "tab:grey"}
    for ax, col, title in ((axes[0], "hypothesis", "the model on the grasped hypothesis"),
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
    fig.suptitle(f"Grasp-success model vs the physics, training suites only ({len(t)} executed "
                 "grasps; marker area ~ n)", fontsize=10)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=120)


def run_trials(out: Path, suite: str, scenes: range, camera_noise: bool) -> None:
    """Grasp trials of ``scenes``, one JSON line per trial appended to ``out`` as each scene
    ends (an interrupted run keeps its finished scenes; a scene already in ``out`` is skipped)."""
    done = set()
    if out.exists():
        done = {(r["scene"], r["noise"]) for r in map(json.loads, out.read_text().splitlines())}
    out.parent.mkdir(parents=True, exist_ok=True)
    for scene in scenes:
        if (f"{suite}/{scene}", camera_noise) in done:
            continue
        rows = trial_rows(suite, scene, camera_noise=camera_noise)
        with out.open("a") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")
        print(f"{suite} scene {scene}: {len(rows)} trials", flush=True)


def load_rows(folders: list[Path], files: list[Path]) -> pd.DataFrame:
    """Grasps of the finished episodes in ``folders`` and of JSON-lines ``files``."""
    rows = [r for f in folders for p in sorted(f.glob("*.mcap"))
            if p.with_suffix(".row.json").exists() for r in rows_of(p)]  # finished episodes
    rows += [json.loads(line) for t in files for line in t.read_text().splitlines() if line]
    t = pd.DataFrame(rows)
    t["occ_bin"] = pd.cut(t["occlusion"], OCC_BINS, right=False, labels=OCC_LABELS).astype(str)
    return t


def report(t: pd.DataFrame, md_path: Path | None, png: Path | None) -> dict:
    sections = {}
    for name, sub in (("episodes", t[t["source"] == "episode"]),
                      ("trials", t[t["source"] == "trial"]), ("all", t)):
        if sub.empty:
            continue
        sections[name] = {"table": table_md(sub), "candidates": candidates_md(sub)}
        print(f"## {name} ({len(sub)} grasps, {sub['scene'].nunique()} scenes)")
        print(sections[name]["table"])
        print(sections[name]["candidates"])
    cv = cross_validate(t)
    sections["cv"] = cv_md(cv, t["scene"].nunique())
    print(sections["cv"])
    sections["quality"] = quality_md(t, cv["γ fitted"]["full_fit"][0])
    print(sections["quality"])
    if md_path is not None:
        md_path.parent.mkdir(parents=True, exist_ok=True)
        md_path.write_text("\n\n".join(
            f"### {k}\n\n{v['table']}\n\n{v['candidates']}" if isinstance(v, dict)
            else f"### {k}\n\n{v}" for k, v in sections.items()) + "\n")
    if png is not None:
        reliability(t, png)
    return {k: v for k, v in cv.items()}


def decisions_changed(paths: list[Path], exponent: float) -> list[dict]:
    """Open-loop: each recorded step's decision made again, on the recorded belief with the
    recorded seed, by the recorded method with the success model's ``quality_exponent`` set to
    ``exponent`` instead of the recorded one; whether the chosen action changes. (Closed-loop
    episodes diverge after the first changed step; this counts the steps where they could.)"""
    from dataclasses import asdict, replace

    from objcomp_replay.episode.step import decide_step, planner_config, step_seeds
    from objcomp_replay.replay.reader import EpisodeReader

    rows = []
    for path in paths:
        reader = EpisodeReader(path)
        config = reader.config
        if config.suite.endswith("-v2"):
            raise SystemExit(f"{path}: {config.suite} is an evaluation suite")
        new = replace(config, planner={**asdict(planner_config(config)),
                                       "quality_exponent": exponent})
        for rec in reader.steps():
            d = decide_step(config.method, rec.belief, rec.percept, list(rec.history), new,
                            step_seeds(config, rec.step)["decide"])
            rows.append({"episode": path.stem, "method": config.method, "task": config.task,
                         "step": rec.step, "recorded": str(rec.decision.action),
                         "new": str(d.action), "changed": d.action != rec.decision.action})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    tr = sub.add_parser("trials", help="grasp trials on training scenes (appends JSON lines)")
    tr.add_argument("out", type=Path)
    tr.add_argument("--suite", default="search-v1")
    tr.add_argument("--first", type=int, default=0)
    tr.add_argument("--scenes", type=int, default=1)
    tr.add_argument("--noise", action="store_true", help="Kinect noise model on the frames")
    er = sub.add_parser("episodes", help="the executed grasps of recorded episodes as JSON lines")
    er.add_argument("out", type=Path)
    er.add_argument("folders", type=Path, nargs="+", help="folders of recorded episodes")
    rp = sub.add_parser("report", help="calibration table, variants, cross-validation, figure")
    rp.add_argument("folders", type=Path, nargs="*", help="folders of recorded episodes")
    rp.add_argument("--rows", type=Path, nargs="*", default=[],
                    help="JSON-lines files written by 'trials' or 'episodes'")
    rp.add_argument("--md", type=Path, default=None)
    rp.add_argument("--png", type=Path, default=None)
    dc = sub.add_parser("decisions", help="recorded steps whose decision a new exponent changes")
    dc.add_argument("folders", type=Path, nargs="+")
    dc.add_argument("--exponent", type=float, required=True)
    args = ap.parse_args()
    if args.cmd == "decisions":
        paths = [p for f in args.folders for p in sorted(f.glob("*.mcap"))
                 if p.with_suffix(".row.json").exists()]
        d = pd.DataFrame(decisions_changed(paths, args.exponent))
        print(d.groupby(["task", "method"])["changed"].agg(["sum", "size"]).to_string())
        print(f"changed {int(d['changed'].sum())} of {len(d)} recorded decisions")
        return
    if args.cmd == "trials":
        run_trials(args.out, args.suite, range(args.first, args.first + args.scenes), args.noise)
        return
    if args.cmd == "episodes":
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with args.out.open("w") as f:
            for folder in args.folders:
                for p in sorted(folder.glob("*.mcap")):
                    if p.with_suffix(".row.json").exists():  # finished episodes only
                        for r in rows_of(p):
                            f.write(json.dumps(r) + "\n")
        return
    t = load_rows(args.folders, args.rows)
    cv = report(t, args.md, args.png)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"folders": [f.name for f in args.folders],
                               "rows": [f.name for f in args.rows],
                               "cv": {k: {**v, "full_fit": list(v["full_fit"])}
                                      for k, v in cv.items()},
                               "grasps": t.drop(columns=["occ_bin"]).to_dict(orient="records")},
                              indent=1, default=str))


if __name__ == "__main__":
    main()
