"""Time per episode step by stage, recording overhead, bytes per step and peak memory.

Targets (issue 6): recording under 10% of a step; a full POMDP decision step (render, perceive,
belief, decide, execute, record) under 4 s at 640x480 on a 2-core machine. The paper's reference:
one full move took 79.9 s on the robot, of which MCMC took 8.8 s.

    .venv/bin/python benchmarks/episode_bench.py [--scenes 2] [--max-steps 3] [--methods pomdp,...]
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path

from objcomp_replay.sim.runner import make_config, run_episode
from objcomp_replay.methods import builtin_names

METHODS = tuple(builtin_names())  # the paper's four

STAGES = ("render", "perceive", "belief", "decide", "execute", "record")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="search")
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--max-steps", type=int, default=3)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--resolution", default="640x480")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = ap.parse_args()
    width, height = (int(v) for v in args.resolution.split("x"))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for method in args.methods.split(","):
            for scene in range(args.scenes):
                config = make_config(args.task, method, scene, scene, max_steps=args.max_steps,
                                     width=width, height=height)
                t = time.perf_counter()
                res = run_episode(config, Path(tmp))
                wall = time.perf_counter() - t
                steps = max(res.steps, 1)
                per_stage = {s: res.timings.get(s, 0.0) / steps for s in STAGES}
                step_s = sum(per_stage.values())
                rows.append({
                    "method": method, "scene": scene, "steps": res.steps, "wall_s": wall,
                    "build_s": res.timings.get("build", 0.0), **{f"{k}_s": v for k, v in
                                                                 per_stage.items()},
                    "step_s": step_s, "record_share": per_stage["record"] / step_s,
                    "mcap_bytes_per_step": res.mcap_path.stat().st_size / steps,
                    "rrd_bytes_per_step": res.rrd_path.stat().st_size / steps,
                })
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"episode benchmark: task {args.task}, {args.resolution}, {args.scenes} scene(s), "
          f"<= {args.max_steps} steps")
    header = f"{'method':<22}{'step s':>8}" + "".join(f"{s:>10}" for s in STAGES) + \
             f"{'rec %':>7}{'MCAP MB':>9}{'RRD MB':>8}"
    print(header)
    summary = {}
    for method in args.methods.split(","):
        mine = [r for r in rows if r["method"] == method]
        avg = {k: sum(r[k] for r in mine) / len(mine) for k in mine[0] if k not in ("method",)}
        summary[method] = avg
        print(f"{method:<22}{avg['step_s']:>8.2f}"
              + "".join(f"{avg[s + '_s']:>10.3f}" for s in STAGES)
              + f"{100 * avg['record_share']:>6.1f}%{avg['mcap_bytes_per_step'] / 1e6:>9.2f}"
              f"{avg['rrd_bytes_per_step'] / 1e6:>8.2f}")
    print(f"peak resident memory: {peak_mb:.0f} MB")
    pomdp = summary.get("pomdp")
    if pomdp:
        print(f"POMDP step {pomdp['step_s']:.2f} s vs target 4 s (ratio {pomdp['step_s'] / 4:.2f}); "
              f"paper robot move 79.9 s (ratio {pomdp['step_s'] / 79.9:.3f})")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "episode_bench.json").write_text(json.dumps(
        {"task": args.task, "resolution": args.resolution, "rows": rows, "per_method": summary,
         "peak_rss_mb": peak_mb}, indent=2))
    print(f"wrote {args.out / 'episode_bench.json'}")


if __name__ == "__main__":
    main()
