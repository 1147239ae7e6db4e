"""How machine-dependent are physics episodes once every machine starts from the same pile?

Every evaluation scene now starts from its stored settled state (``objcomp_replay.sim.settled``),
so the initial frame, percept, belief and first decision are the same on every machine. What can
still differ between CPUs is the contact dynamics of the moves that follow: a different rounding
in pybullet's solver is a perturbation of the order of 1e-16 m per step that chaotic contacts may
amplify. This script measures that amplification directly instead of guessing it: it runs each
episode of an experiment twice on this machine, once from the stored state and once from the
stored state with every object displaced by ``--um`` micrometres (a seeded random direction per
object; far larger than a rounding difference, far smaller than anything a camera sees), and
counts the episodes whose outcomes (action, success, lifted bodies, destination at any step) or
total reward change.

    .venv/bin/python benchmarks/perturbation_bench.py --experiment search-physics --scenes 30
    .venv/bin/python benchmarks/perturbation_bench.py --experiment clearing --scenes 30

Prints one line per method and writes ``--json`` (default benchmarks/results/perturbation_<exp>.json).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np


def perturbed_state(state: np.ndarray, n_objects: int, um: float, seed: int) -> np.ndarray:
    """``state`` (SimWorld.snapshot layout) with each object's position moved by ``um`` µm in a
    seeded random direction; the gripper (the last body) and everything else untouched."""
    out = np.array(state, dtype=np.float64, copy=True)
    rng = np.random.default_rng([seed, n_objects])
    for k in range(n_objects):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        base = 4 + 13 * k
        out[base:base + 3] += um * 1e-6 * d
    return out


def _trace(mcap: Path) -> list[tuple]:
    from objcomp_replay.replay.reader import EpisodeReader

    rows = []
    for rec in EpisodeReader(mcap).steps():
        o = rec.outcome
        rows.append((rec.decision.action.label,
                     None if o is None else (bool(o.success), tuple(o.lifted_bodies), o.destination,
                                             float(o.reward))))
    return rows


def one_episode(args: tuple) -> dict:
    """The same episode from the stored state and from the perturbed one (a worker's job)."""
    config, um, out = args
    from objcomp_replay.sim.runner import run_episode
    from objcomp_replay.sim import load_scene
    from objcomp_replay.sim.settled import stored_scene

    spec = load_scene(config.suite, config.scene_index)
    stored = stored_scene(spec)
    if stored is None:
        raise RuntimeError(f"{config.suite}[{config.scene_index}] has no stored settled state")
    out = Path(out)
    base = run_episode(config, out / "base", rrd=False)
    pert = run_episode(config, out / "perturbed", rrd=False, name=base.name,
                       start_state=perturbed_state(stored.state, len(spec.objects), um,
                                                   config.scene_index))
    tb, tp = _trace(base.mcap_path), _trace(pert.mcap_path)
    first = next((i for i, (a, b) in enumerate(zip(tb, tp)) if a != b),
                 None if len(tb) == len(tp) else min(len(tb), len(tp)))
    return {"scene": config.scene_index, "method": config.method,
            "reward_base": base.total_reward, "reward_perturbed": pert.total_reward,
            "steps_base": len(tb), "steps_perturbed": len(tp),
            "changed": first is not None, "first_changed_step": first,
            "reward_changed": base.total_reward != pert.total_reward,
            "first_decision_same": bool(tb and tp and tb[0][0] == tp[0][0])}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--experiment", default="search-physics", choices=("search-physics", "clearing"))
    ap.add_argument("--scenes", type=int, default=30)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--um", type=float, default=1.0, help="displacement of every object (µm)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()

    from objcomp_replay.reproduce.experiments import EXPERIMENTS, episode_configs

    exp = EXPERIMENTS[args.experiment]
    configs = episode_configs(exp, range(args.first, args.first + args.scenes), args.seed, 1)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(c, args.um, str(Path(tmp) / f"{i:04d}")) for i, c in enumerate(configs)]
        with ProcessPoolExecutor(max_workers=args.workers,
                                 mp_context=multiprocessing.get_context("spawn")) as pool:
            rows = list(pool.map(one_episode, jobs))
    wall = time.perf_counter() - t0
    out = args.json or Path(__file__).parent / "results" / f"perturbation_{args.experiment}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    # the episode pairs first: an hour of physics must survive any fault in the summary below
    out.with_suffix(".rows.json").write_text(json.dumps(rows, indent=1) + "\n")
    summary = {}
    for m in exp.method_names():
        mine = [r for r in rows if r["method"] == m]
        changed = sum(r["changed"] for r in mine)
        summary[m] = {"episodes": len(mine), "changed": changed,
                      "reward_changed": sum(r["reward_changed"] for r in mine),
                      "first_decision_same": sum(r["first_decision_same"] for r in mine),
                      "mean_reward_base": float(np.mean([r["reward_base"] for r in mine])),
                      "mean_reward_perturbed": float(np.mean([r["reward_perturbed"] for r in mine]))}
        s = summary[m]
        print(f"{m:22s} {s['changed']:3d}/{s['episodes']} episodes change an outcome, "
              f"{s['reward_changed']:3d} their reward; mean reward {s['mean_reward_base']:.2f} -> "
              f"{s['mean_reward_perturbed']:.2f}")
    print(f"{len(rows)} episode pairs in {wall:.0f} s on {args.workers} workers")
    out.write_text(json.dumps({"experiment": args.experiment, "scenes": [args.first, args.first + args.scenes],
                               "seed": args.seed, "um": args.um, "wall_s": wall,
                               "summary": summary, "episodes": rows}, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
