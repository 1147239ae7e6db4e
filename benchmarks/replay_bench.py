"""Replay benchmark: counterfactual throughput per method and verify time vs the original compute.

Records one episode with the live loop (default: table clearing, max-utility, 6 steps, 320x240,
the default MCMC and planner settings), then measures in the same run
  - counterfactual replay throughput, steps per second for each of the four methods, both
    decide-only (records already in memory) and end to end (reading the MCAP included);
  - `verify` time relative to the original episode's compute time (perceive + belief + decide as
    recorded), and relative to its whole step time (render, execute and record included): cold
    (a fresh `objcomp-replay verify` process, paying imports and numba compilation as the
    original episode did at its first step) and warm (steps after the first, in this process).
Counterfactual throughput is measured after one untimed warm-up step per method (compilation).
Figures are printed and written to benchmarks/results/replay_bench.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from objcomp_replay.sim.runner import make_config, run_episode  # noqa: E402
from objcomp_replay.replay.counterfactual import counterfactual_episode, step_rows  # noqa: E402
from objcomp_replay.replay.reader import EpisodeReader  # noqa: E402
from objcomp_replay.replay.verify import verify_episode  # noqa: E402
from objcomp_replay.methods import builtin_names  # noqa: E402

METHODS = tuple(builtin_names())  # the paper's four

COMPUTE = ("perceive", "belief", "decide")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="clearing")
    ap.add_argument("--method", default="max-utility", help="the executed method")
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--scene", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--resolution", default="320x240")
    ap.add_argument("--repeats", type=int, default=1,
                    help="timed passes per method (best kept)")
    args = ap.parse_args()
    width, height = (int(v) for v in args.resolution.split("x"))

    with tempfile.TemporaryDirectory() as tmp:
        config = make_config(args.task, args.method, args.scene, args.seed,
                             max_steps=args.steps, width=width, height=height)
        t = time.perf_counter()
        episode = run_episode(config, Path(tmp), rrd=False)
        episode_s = time.perf_counter() - t
        path = episode.mcap_path
        t = time.perf_counter()
        records = list(EpisodeReader(path).steps())
        read_s = time.perf_counter() - t
        n = len(records)
        recorded_compute = sum(r.timings.get(s, 0.0) for r in records for s in COMPUTE)
        recorded_total = sum(sum(r.timings.values()) for r in records)
        print(f"episode: {path.name}, {n} step(s), recorded in {episode_s:.2f} s "
              f"(compute {recorded_compute:.2f} s, all stages {recorded_total:.2f} s); "
              f"reading all steps back {read_s:.2f} s")

        throughput = {}
        for method in METHODS:
            step_rows(records[0], config, [method], episode=path.stem)  # warm-up: compilation
            best_decide = best_e2e = float("inf")
            for _ in range(args.repeats):
                t = time.perf_counter()
                for rec in records:
                    step_rows(rec, config, [method], episode=path.stem)
                best_decide = min(best_decide, time.perf_counter() - t)
                t = time.perf_counter()
                counterfactual_episode(path, [method])
                best_e2e = min(best_e2e, time.perf_counter() - t)
            throughput[method] = {"decide_only_steps_per_s": n / best_decide,
                                  "end_to_end_steps_per_s": n / best_e2e,
                                  "decide_only_s": best_decide, "end_to_end_s": best_e2e}
            print(f"counterfactual {method:>20}: {n / best_decide:7.2f} steps/s decide-only, "
                  f"{n / best_e2e:7.2f} steps/s end to end")

        t = time.perf_counter()
        cold = subprocess.run([sys.executable, "-m", "objcomp_replay", "verify", "--quiet",
                               str(path)], capture_output=True, text=True,
                              env={**os.environ, "PYTHONPATH": str(HERE.parent)})
        cold_wall = time.perf_counter() - t
        print(f"verify (fresh process, cold): exit {cold.returncode}, {cold_wall:.2f} s = "
              f"{cold_wall / recorded_compute:.2f}x the recorded compute time")
        t = time.perf_counter()
        result = verify_episode(path)
        verify_wall = time.perf_counter() - t
        later = result.steps[1:]
        warm_replay = sum(s.replay_s for s in later)
        warm_recorded = sum(s.recorded_compute_s for s in later)
        warm_ratio = warm_replay / warm_recorded if warm_recorded else float("nan")
        t = time.perf_counter()
        verify_episode(path, perception=False)
        verify_np_wall = time.perf_counter() - t
        print(f"verify: {'identical' if result.ok else 'DIFFERS'}; {verify_wall:.2f} s wall = "
              f"{verify_wall / recorded_compute:.2f}x the recorded compute time, "
              f"{verify_wall / recorded_total:.2f}x the recorded step time "
              f"(re-computation alone {result.replay_s:.2f} s = "
              f"{result.replay_s / recorded_compute:.2f}x; without perception {verify_np_wall:.2f} s"
              f" = {verify_np_wall / recorded_compute:.2f}x)")
        print(f"verify warm (steps 1..{n - 1}): re-computation {warm_replay:.2f} s vs recorded "
              f"{warm_recorded:.2f} s = {warm_ratio:.2f}x")

    out = {"machine": platform.platform(), "python": platform.python_version(),
           "episode": {"task": args.task, "method": args.method, "steps": n,
                       "resolution": args.resolution, "recorded_compute_s": recorded_compute,
                       "recorded_step_time_s": recorded_total, "record_wall_s": episode_s,
                       "read_all_steps_s": read_s},
           "counterfactual": throughput,
           "verify": {"identical": result.ok, "wall_s": verify_wall,
                      "cold_process_wall_s": cold_wall, "cold_exit_code": cold.returncode,
                      "cold_ratio_to_recorded_compute": cold_wall / recorded_compute,
                      "warm_steps_recompute_s": warm_replay,
                      "warm_steps_recorded_compute_s": warm_recorded,
                      "warm_ratio": warm_ratio,
                      "ratio_to_recorded_compute": verify_wall / recorded_compute,
                      "ratio_to_recorded_step_time": verify_wall / recorded_total,
                      "recompute_s": result.replay_s,
                      "recompute_ratio_to_recorded_compute": result.replay_s / recorded_compute,
                      "without_perception_wall_s": verify_np_wall,
                      "without_perception_ratio": verify_np_wall / recorded_compute}}
    (HERE / "results").mkdir(exist_ok=True)
    (HERE / "results" / "replay_bench.json").write_text(json.dumps(out, indent=2))
    print("written: benchmarks/results/replay_bench.json")
    return 0 if result.ok and cold.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
