"""A POMDP decision on recorded search scenes against one in the planning benchmark (issue 37, item 3).

The issue's figures: median 0.276 s per decision in ``planning_bench.py`` but 0.8 s per decide
stage in the search episodes. This script measures both in one run, on the same code and
machine load, and splits each decision into what is planning and what is not:

- benchmark: ``planning_bench.scenes`` (synthetic piles, the real belief stage), task search
  (and both tasks, planning_bench's own median);
- search scenes: ``simulate --method pomdp`` on TRAINING-suite search scenes (search-v1; no
  evaluation scene is used to tune anything here, and nothing is tuned), then every recorded
  step decided again with the recording's inputs and seed (``replay.counterfactual``), timed.

For each: the median decision's seconds, its parts (hypothesis tables, action set, solver,
the rest), particle steps per decision and particle steps per solver second. A decision's
solver time is its particle steps over the rate; so the ratio of the medians splits into the
ratio of planning work (steps) and of speed (rate). Prints them and writes
``benchmarks/results/search_decision.json``.

    .venv/bin/python benchmarks/search_decision.py [--scenes 4] [--bench-scenes 4] [--max-steps 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from planning_bench import scenes as bench_scenes  # noqa: E402

from objcomp_replay import provenance  # noqa: E402
from objcomp_replay.methods import decide  # noqa: E402
from objcomp_replay.planning.manipulation import PlannerConfig  # noqa: E402
from objcomp_replay.types import TASKS  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "search_decision.json"
METHOD = "pomdp"


def _row(seconds: float, timings: dict, info: dict, n_hyp: int, n_comp: int) -> dict:
    parts = {k: float(timings.get(k, 0.0)) for k in ("tables", "action_set", "solver")}
    return {"seconds": seconds, **parts, "other": seconds - sum(parts.values()),
            "particle_steps": int(info.get("particle_steps", 0)),
            "n_actions": len(info.get("action_set", [])), "n_hypotheses": n_hyp,
            "n_compositions": n_comp}


def benchmark_rows(n: int, tasks: tuple[str, ...]) -> list[dict]:
    config = PlannerConfig()
    rows = []
    for seed, pc, belief in bench_scenes(n):
        for task in tasks:
            t = time.perf_counter()
            d = decide(METHOD, belief, pc, [], task, config=config, seed=seed)
            rows.append(_row(time.perf_counter() - t, d.timings, d.info, len(belief.hypotheses),
                             len(belief.weights)) | {"task": task})
    return rows


def search_rows(n: int, max_steps: int, folder: Path) -> list[dict]:
    from objcomp_replay.replay.counterfactual import decide_counterfactual
    from objcomp_replay.replay.reader import EpisodeReader

    subprocess.run([sys.executable, "-m", "objcomp_replay", "simulate", "--task", "search",
                    "--suite", "search-v1", "--method", METHOD, "--scenes", str(n), "--seed", "0",
                    "--max-steps", str(max_steps), "--out", str(folder), "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)
    rows = []
    for path in sorted(folder.glob("*.mcap")):
        reader = EpisodeReader(path)
        for record in reader.steps():
            d, seconds = decide_counterfactual(METHOD, record.belief, record, reader.config)
            rows.append(_row(seconds, d.timings, d.info, len(record.belief.hypotheses),
                             len(record.belief.weights)))
    return rows


def summary(rows: list[dict]) -> dict:
    med = {k: statistics.median(r[k] for r in rows)
           for k in ("seconds", "tables", "action_set", "solver", "other", "particle_steps",
                     "n_actions", "n_hypotheses", "n_compositions")}
    solver = sum(r["solver"] for r in rows)
    med["steps_per_solver_s"] = sum(r["particle_steps"] for r in rows) / solver if solver else 0.0
    med["decisions"] = len(rows)
    return med


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=4, help="search-v1 scenes to record")
    ap.add_argument("--bench-scenes", type=int, default=4, help="planning_bench scenes")
    ap.add_argument("--max-steps", type=int, default=3)
    args = ap.parse_args()
    benchmark_rows(1, ("search",))  # warms the kernels
    both = benchmark_rows(args.bench_scenes, TASKS)
    bench = [r for r in both if r["task"] == "search"]
    with tempfile.TemporaryDirectory() as tmp:
        search = search_rows(args.scenes, args.max_steps, Path(tmp))
    b, s = summary(bench), summary(search)
    print(f"{'median per decision':24s} {'benchmark':>10s} {'search':>10s} {'ratio':>7s}")
    for k in ("seconds", "tables", "action_set", "solver", "other", "particle_steps",
              "steps_per_solver_s", "n_actions", "n_hypotheses", "n_compositions", "decisions"):
        ratio = s[k] / b[k] if b[k] else float("nan")
        print(f"{k:24s} {b[k]:10.4g} {s[k]:10.4g} {ratio:7.3f}")
    print(f"search / benchmark: {s['seconds'] / b['seconds']:.2f}x the time; planning work "
          f"{s['particle_steps'] / b['particle_steps']:.2f}x the particle steps at "
          f"{s['steps_per_solver_s'] / b['steps_per_solver_s']:.2f}x the rate")
    a = summary(both)
    print(f"the benchmark's POMDP median over both tasks (planning_bench's figure): "
          f"{a['seconds']:.3f} s; search decisions / that: {s['seconds'] / a['seconds']:.2f}x")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"provenance": provenance.current(), "load_average": os.getloadavg(),
                               "benchmark": b, "search": s,
                               "ratio_seconds": s["seconds"] / b["seconds"],
                               "benchmark_both_tasks": a,
                               "ratio_to_both_tasks": s["seconds"] / a["seconds"],
                               "benchmark_rows": both, "search_rows": search},
                              indent=2, default=float) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
