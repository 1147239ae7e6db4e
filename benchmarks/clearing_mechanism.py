"""Clearing's mechanism (issue 23 item 6): at how many steps does Best segmentation's one
composition offer no grasp above its stop threshold?

Best segmentation stops when every grasp on an object of the most likely composition has an
expected reward <= 1e-12 (``planning.manipulation.greedy.greedy_choice``): in clearing, when each of
them is infeasible (wider than the hand, a finger's path blocked, or a repeat of a failed grasp).
The paper's Maximum-utility advantage came from that stop. This script counts it on the TRAINING
suite clearing-v1 under three conditions:

- ``sim``: noise-free frames, the simulated pair model (what ``reproduce`` runs);
- ``noise``: the same scenes with the Kinect noise model on (``--camera-noise``);
- ``real-pair``: the frames of the ``sim`` episodes perceived again with the real-frame pair
  model (``--pair-model datasets/models/pair_model_real.json``) and the belief re-estimated with
  the step's own seeds; a paired, open-loop count on identical frames.

Every recorded step of both methods' episodes counts (a Maximum-utility step is a counterfactual
"would Best segmentation stop here"). Reported with Wilson 95 % intervals.

    python benchmarks/clearing_mechanism.py run OUT --scenes 8          # episodes (slow)
    python benchmarks/clearing_mechanism.py count OUT [--conditions sim,noise,real-pair]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
REAL_PAIR_MODEL = ROOT / "datasets" / "models" / "pair_model_real.json"
RESULTS = ROOT / "benchmarks" / "results" / "clearing_mechanism.json"
STOP_VALUE = 1e-12  # policies._greedy: a best value at or below this stops


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial share (0, 1 for n = 0)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return float(max(0.0, c - h)), float(min(1.0, c + h))


def run(out: Path, scenes: int, first: int, seed: int, workers: int, suite: str,
        conditions: list[str]) -> None:
    from objcomp_replay.reproduce.experiments import EXPERIMENTS, run_physics

    exp = replace(EXPERIMENTS["clearing"], suite=suite)
    for name, noise in (("sim", False), ("noise", True)):
        if name not in conditions:
            continue
        table, _, errors = run_physics(exp, range(first, first + scenes), seed, 1, out / name,
                                       workers=workers, agreement=False, progress=False,
                                       camera_noise=noise)
        print(name, len(table), "episodes", "errors:", errors, flush=True)


def best_composition_offer(percept, belief, history, task: str, config) -> dict:
    """What Best segmentation's composition offers at one step (no decision is re-made)."""
    from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table

    table = build_hypothesis_table(percept, belief, history, config)
    if table.n_hypotheses == 0 or table.weights.size == 0:
        return {"members": 0, "best": 0.0, "stop": True, "wide": 0, "blocked": 0, "repeat": 0,
                "graspable": 0}
    success = table.root_success()
    c = belief.most_likely()
    members = [int(h) for h in belief.composition_hypotheses[c]]
    # _greedy's value of grasp k: its best success on an object of the composition
    best = float(success[np.ix_(members, members)].max()) if members else 0.0
    gripper = config.gripper()
    wide = sum(1 for k in members if table.geometry[k] is not None
               and table.geometry[k].grasp.opening > gripper.max_opening)
    blocked = sum(1 for k in members if bool(table.blockers[k].any()))
    repeat = sum(1 for k in members if bool(table.repeat[k]))
    graspable = sum(1 for k in members if float(success[k, members].max()) > STOP_VALUE)
    return {"members": len(members), "best": best, "stop": best <= STOP_VALUE, "wide": wide,
            "blocked": blocked, "repeat": repeat, "graspable": graspable}


def count(folder: Path, real_pair: bool, steps: int | None = None) -> list[dict]:
    from objcomp_replay.episode.step import believe_and_decide, planner_config
    from objcomp_replay.replay.reader import EpisodeReader

    rows = []
    for path in sorted(folder.glob("*.mcap")):
        if not path.with_suffix(".row.json").exists():
            continue  # still running (or interrupted): only finished episodes count
        reader = EpisodeReader(path)
        config = reader.config
        planner = planner_config(config)
        for rec in reader.steps():
            if steps is not None and rec.step >= steps:
                break
            percept, belief = rec.percept, rec.belief
            if real_pair:
                from objcomp_replay.episode.pair_model_choice import perception_config_for
                from objcomp_replay.perception import perceive

                f = rec.frame
                percept = perceive(f.rgb, f.depth, f.K, f.T_world_camera,
                                   perception_config_for(REAL_PAIR_MODEL))
                bs = replace(config, method="best-segmentation")
                belief, _, _, _ = believe_and_decide(bs, rec.step, percept, list(rec.history))
            offer = best_composition_offer(percept, belief, list(rec.history), config.task, planner)
            rows.append({"episode": path.stem, "method": config.method, "step": rec.step,
                         "recorded_stop": bool(rec.decision.stop), **offer})
    return rows


def summarise(rows: list[dict]) -> dict:
    n = len(rows)
    k = sum(r["stop"] for r in rows)
    lo, hi = wilson(k, n)
    first = [r for r in rows if r["step"] == 0]
    k0 = sum(r["stop"] for r in first)
    return {"steps": n, "stop_steps": k, "share": k / n if n else None, "wilson95": [lo, hi],
            "first_steps": len(first), "first_step_stops": k0,
            "episodes_with_a_stop_step": len({r["episode"] for r in rows if r["stop"]}),
            "episodes": len({r["episode"] for r in rows}),
            "median_best_success": float(np.median([r["best"] for r in rows])) if rows else None,
            "steps_with_a_too_wide_member": sum(r["wide"] > 0 for r in rows),
            "steps_with_a_blocked_member": sum(r["blocked"] > 0 for r in rows),
            "members_per_step": float(np.mean([r["members"] for r in rows])) if rows else None,
            "graspable_members_per_step": (float(np.mean([r["graspable"] for r in rows]))
                                           if rows else None),
            "min_graspable_members": min((r["graspable"] for r in rows), default=None),
            "share_of_members_too_wide": (sum(r["wide"] for r in rows)
                                          / max(1, sum(r["members"] for r in rows))),
            "share_of_members_blocked": (sum(r["blocked"] for r in rows)
                                         / max(1, sum(r["members"] for r in rows)))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("out", type=Path)
    r.add_argument("--scenes", type=int, default=8)
    r.add_argument("--first", type=int, default=0)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--workers", type=int, default=1)
    r.add_argument("--suite", default="clearing-v1")
    r.add_argument("--conditions", default="sim,noise")
    c = sub.add_parser("count")
    c.add_argument("out", type=Path)
    c.add_argument("--conditions", default="sim,noise,real-pair",
                   help="which to count (real-pair re-perceives the sim frames: slow)")
    c.add_argument("--results", type=Path, default=RESULTS)
    c.add_argument("--steps", type=int, default=None,
                   help="real-pair: only each episode's first STEPS steps (re-perception is slow)")
    args = ap.parse_args()
    if args.cmd == "run":
        run(args.out, args.scenes, args.first, args.seed, args.workers, args.suite,
            args.conditions.split(","))
        return
    wanted = args.conditions.split(",")
    result = {}
    for name in ("sim", "noise"):
        folder = args.out / name / "episodes"
        if name in wanted and folder.is_dir():
            result[name] = count(folder, False)
    if "real-pair" in wanted and (args.out / "sim" / "episodes").is_dir():
        result["real-pair"] = count(args.out / "sim" / "episodes", True, args.steps)
    summary = {name: {"all": summarise(rows),
                      **{m: summarise([x for x in rows if x["method"] == m])
                         for m in sorted({x["method"] for x in rows})}}
               for name, rows in result.items()}
    print(json.dumps(summary, indent=1))
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps({"folder": args.out.name, "summary": summary, "rows": result},
                                  indent=1))


if __name__ == "__main__":
    main()
