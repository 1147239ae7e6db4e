"""Where the researcher's loop spends its time: per stage and per function, as shares.

A change meant to speed up ``reproduce`` should be aimed at a measured cost. This runs, in one
process (no worker pool, so the profiler sees every call), a fixed set of TRAINING-suite work:

1. episodes: ``--scenes`` scenes (0, 1, ...) of search-v1 and of clearing-v1, every built-in
   method, at most ``--max-steps`` moves, at 640x480, episode seed ``--seed + scene`` (the
   seeds ``simulate`` derives); no Rerun file (``reproduce`` writes none by default);
2. counterfactual: every built-in method's decision at every recorded step of those recordings
   (``counterfactual_episode`` with ``reuse_executed``, what ``reproduce``'s agreement phase runs
   per recording: the executed method's decisions are taken from the recording just made);
3. model protocol: the search-model experiment's unit of work (``reproduce.experiments.
   model_rows``, one run, at most ``--model-steps`` moves) from the first step of the first
   ``--model-recordings`` search-v1 Best-segmentation recordings (their first step is the
   initial scene, as in ``reproduce``'s own one-move recordings).

Every phase runs under its own ``cProfile.Profile``; their statistics are merged for the whole.
The stage table takes the episodes' recorded stage timings (compile, build, render, perceive,
belief, decide, execute, record; ``episode other`` is an episode's wall time outside them: the
writers and the loop) and the two later phases' wall times, as shares of the total wall time.
The function tables give the top ``--top`` functions by cumulative and by own time, as shares of
the profiled total (the own times of all functions add up to it). cProfile's own overhead
inflates Python-heavy code (numba kernels and C calls count as one call each); ``--no-profile``
gives the stage table without it, to judge how much. Only training suites are read; no plan
changes (nothing here sets an option a recorded run does not).

    .venv/bin/python benchmarks/profile_loop.py [--quick] [--scenes 2] [--max-steps 3] [--out DIR]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import platform
import pstats
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

SUITES = {"search": "search-v1", "clearing": "clearing-v1"}  # training suites only
EPISODE_STAGES = ("compile", "build", "render", "perceive", "belief", "decide", "execute",
                  "record")
STAGES = EPISODE_STAGES + ("episode other", "counterfactual", "model protocol")
PHASES = ("episodes", "counterfactual", "model protocol")
REPO = Path(__file__).resolve().parents[1]


def _where(file: str) -> str:
    """A function's file shortened to its package path (no machine paths in the output)."""
    for marker in ("site-packages/", "dist-packages/"):
        if marker in file:
            return file.split(marker, 1)[1]
    try:
        return str(Path(file).resolve().relative_to(REPO))
    except ValueError:
        return Path(file).name if file.startswith("/") else file


def _label(key: tuple[str, int, str]) -> str:
    file, line, func = key
    if file == "~":  # a built-in (C) function
        return func
    return f"{_where(file)}:{line}({func})"


def function_tables(stats: pstats.Stats, top: int) -> dict[str, Any]:
    """Top functions by own (tottime) and cumulative time, as shares of the profiled total."""
    # key -> (cc, nc, tt, ct, callers); merged statistics may hold one function under two
    # keys that print alike, so the rows are summed by the printed name
    entries: dict[str, tuple[int, int, float, float]] = {}
    for key, (cc, nc, tt, ct, _callers) in stats.stats.items():  # type: ignore[attr-defined]
        label = _label(key)
        a = entries.get(label, (0, 0, 0.0, 0.0))
        entries[label] = (a[0] + cc, a[1] + nc, a[2] + tt, a[3] + ct)
    total = sum(v[2] for v in entries.values()) or 1.0

    def rows(index: int) -> list[dict[str, Any]]:
        ranked = sorted(entries.items(), key=lambda kv: kv[1][index], reverse=True)[:top]
        return [{"function": k, "calls": v[1], "own_s": v[2], "cum_s": v[3],
                 "own_share": v[2] / total, "cum_share": v[3] / total} for k, v in ranked]

    return {"profiled_s": total, "n_functions": len(entries), "by_own": rows(2),
            "by_cumulative": rows(3)}


def _profiled(profile: bool, func: Callable[[], Any]) -> tuple[Any, float, cProfile.Profile | None]:
    prof = cProfile.Profile() if profile else None
    t = time.perf_counter()
    if prof is not None:
        prof.enable()
    try:
        value = func()
    finally:
        if prof is not None:
            prof.disable()
    return value, time.perf_counter() - t, prof


def run_episodes(scenes: int, max_steps: int, seed: int, methods: tuple[str, ...],
                 out: Path) -> list[dict[str, Any]]:
    """The fixed episode set; one row per episode with its stage totals and wall time."""
    from objcomp_replay.sim.runner import make_config, run_episode

    rows = []
    for task, suite in SUITES.items():
        for scene in range(scenes):
            for method in methods:
                config = make_config(task, method, scene, seed + scene, suite=suite,
                                     max_steps=max_steps)
                t = time.perf_counter()
                res = run_episode(config, out, rrd=False)
                wall = time.perf_counter() - t
                rows.append({"task": task, "suite": suite, "scene": scene, "method": method,
                             "steps": res.steps, "wall_s": wall, "mcap": res.mcap_path.name,
                             **{f"{s}_s": res.timings.get(s, 0.0) for s in EPISODE_STAGES}})
    return rows


def run_counterfactual(paths: list[Path], methods: tuple[str, ...]) -> list[dict[str, Any]]:
    """Every method's decision at every step of every recording; per (task, method) decide time."""
    from objcomp_replay.replay.counterfactual import counterfactual_episode

    out = []
    for path in paths:
        result = counterfactual_episode(path, methods, reuse_executed=True)
        if result.read_error is not None:
            raise SystemExit(f"profile_loop: {path.name}: {result.read_error}")
        for method, group in result.table.groupby("method"):
            out.append({"recording": path.name, "task": result.config.task, "method": method,
                        "decisions": len(group), "decide_s": float(group["decide_s"].sum()),
                        "candidates": int(group["n_candidates"].sum()),
                        "compositions": int(group["n_compositions"].sum())})
    return out


def decision_parts(paths: list[Path]) -> list[dict[str, Any]]:
    """What the recorded decisions' time went to (the methods' own timings: hypothesis tables,
    action set, solver, greedy choice) and their sizes, per task and method; read after the
    profiled phases, so reading costs nothing in the profile."""
    from objcomp_replay.replay.reader import EpisodeReader

    acc: dict[tuple[str, str], dict[str, float]] = {}
    for path in paths:
        reader = EpisodeReader(path)
        key = (reader.config.task, reader.config.method)
        a = acc.setdefault(key, {"decisions": 0})
        for record in reader.steps():
            d = record.decision
            a["decisions"] += 1
            for part, seconds in d.timings.items():
                a[f"{part}_s"] = a.get(f"{part}_s", 0.0) + float(seconds)
            for size in ("n_hypotheses", "n_compositions", "particle_steps"):
                a[size] = a.get(size, 0.0) + float(d.info.get(size, 0))
            a["n_candidates"] = a.get("n_candidates", 0.0) + len(d.candidates)
    return [{"task": t, "method": m, "decisions": int(a["decisions"]),
             **{k: v / max(a["decisions"], 1) for k, v in a.items() if k != "decisions"}}
            for (t, m), a in acc.items()]


def run_model(paths: list[Path], methods: tuple[str, ...], seed: int,
              max_steps: int) -> list[dict[str, Any]]:
    """``reproduce``'s search-model unit (``model_rows``) from each recording's first step."""
    from objcomp_replay.reproduce.experiments import model_rows

    out = []
    for path in paths:
        t = time.perf_counter()
        rows = model_rows(str(path), methods, seed, 1, max_steps)
        out.append({"recording": path.name, "wall_s": time.perf_counter() - t,
                    "moves": {r["method"]: r["moves"] for r in rows}})
    return out


def stage_table(episodes: list[dict[str, Any]], phase_wall: dict[str, float]) -> dict[str, Any]:
    """Seconds and share of the total wall time per stage (the shares add up to 1)."""
    seconds = {s: sum(r[f"{s}_s"] for r in episodes) for s in EPISODE_STAGES}
    seconds["episode other"] = max(phase_wall["episodes"] - sum(seconds.values()), 0.0)
    seconds["counterfactual"] = phase_wall["counterfactual"]
    seconds["model protocol"] = phase_wall["model protocol"]
    total = sum(seconds.values()) or 1.0
    return {s: {"seconds": seconds[s], "share": seconds[s] / total} for s in STAGES}


def per_step_by_method(episodes: list[dict[str, Any]], cf: list[dict[str, Any]]
                       ) -> list[dict[str, Any]]:
    """Mean seconds per step (episodes) and per decision (counterfactual), by task and method."""
    out = []
    for task in SUITES:
        for method in dict.fromkeys(r["method"] for r in episodes):
            mine = [r for r in episodes if r["task"] == task and r["method"] == method]
            steps = sum(r["steps"] for r in mine)
            theirs = [r for r in cf if r["task"] == task and r["method"] == method]
            n_cf = sum(r["decisions"] for r in theirs)
            out.append({"task": task, "method": method, "steps": steps,
                        **{f"{s}_per_step_s": sum(r[f"{s}_s"] for r in mine) / max(steps, 1)
                           for s in ("render", "perceive", "belief", "decide", "execute",
                                     "record")},
                        "cf_decisions": n_cf,
                        "cf_decide_per_decision_s": sum(r["decide_s"] for r in theirs)
                        / max(n_cf, 1)})
    return out


def _load() -> list[float]:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def _print(report: dict[str, Any], top: int) -> None:
    s = report["settings"]
    print(f"profile of the loop: {s['scenes']} scene(s) each of {', '.join(SUITES.values())}, "
          f"{len(s['methods'])} methods, <= {s['max_steps']} steps, seed {s['seed']}; "
          f"model protocol on {s['model_recordings']} recording(s), <= {s['model_steps']} moves; "
          f"cProfile {'on' if s['profile'] else 'off'}; load average {report['load_average']}")
    print(f"\n{'stage':<16}{'seconds':>10}{'share':>8}")
    for name, v in report["stages"].items():
        print(f"{name:<16}{v['seconds']:>10.2f}{100 * v['share']:>7.1f}%")
    print(f"{'total':<16}{report['total_s']:>10.2f}")
    print(f"\n{'task':<10}{'method':<22}{'steps':>6}{'render':>8}{'perceive':>9}{'belief':>8}"
          f"{'decide':>8}{'execute':>8}{'record':>8}{'cf dec':>8}   (s per step / per decision)")
    for r in report["per_method"]:
        print(f"{r['task']:<10}{r['method']:<22}{r['steps']:>6}"
              + "".join(f"{r[k + '_per_step_s']:>{w}.3f}" for k, w in
                        (("render", 8), ("perceive", 9), ("belief", 8), ("decide", 8),
                         ("execute", 8), ("record", 8)))
              + f"{r['cf_decide_per_decision_s']:>8.3f}")
    print("\nrecorded decisions, mean per decision (the methods' own timings, s; sizes)")
    for r in report["decision_parts"]:
        detail = ", ".join(f"{k[:-2]} {v:.3f}" for k, v in r.items() if k.endswith("_s"))
        print(f"{r['task']:<10}{r['method']:<22}{r['decisions']:>3} decisions: {detail}; "
              f"{r['n_hypotheses']:.0f} hypotheses, {r['n_compositions']:.0f} compositions, "
              f"{r['n_candidates']:.0f} candidates"
              + (f", {r['particle_steps']:.0f} particle steps"
                 f" ({r['particle_steps'] / r['solver_s']:.0f}/s of solver)"
                 if r["particle_steps"] and r.get("solver_s") else ""))
    for scope, tables in report["functions"].items():
        for order in ("by_own", "by_cumulative"):
            print(f"\ntop {top} by {order[3:].replace('_', ' ')} time, {scope} "
                  f"(share of {tables['profiled_s']:.1f} s profiled)")
            for r in tables[order]:
                share = r["own_share"] if order == "by_own" else r["cum_share"]
                print(f"{100 * share:>6.1f}%{r['calls']:>10}  {r['function']}")


def main(argv: list[str] | None = None) -> int:
    from objcomp_replay import provenance
    from objcomp_replay.methods import builtin_names

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="1 scene per suite, 1 step, model protocol on 1 recording (for a test)")
    ap.add_argument("--scenes", type=int, default=2, help="scenes per training suite")
    ap.add_argument("--max-steps", type=int, default=3)
    ap.add_argument("--model-recordings", type=int, default=2)
    ap.add_argument("--model-steps", type=int, default=4)
    ap.add_argument("--methods", default=",".join(builtin_names()),
                    help="comma-separated (default: the four built-in methods)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--no-profile", action="store_true",
                    help="stage table only, without cProfile's overhead")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results",
                    help="folder of profile_loop.json")
    args = ap.parse_args(argv)
    if args.quick:
        args.scenes, args.max_steps, args.model_recordings, args.model_steps = 1, 1, 1, 2
    methods = tuple(m for m in args.methods.split(",") if m)
    known = set(builtin_names())
    bad = [m for m in methods if m not in known]
    if bad or not methods:
        print(f"profile_loop: --methods must name built-in methods ({', '.join(sorted(known))}), "
              f"got {args.methods!r}", file=sys.stderr)
        return 2
    if min(args.scenes, args.max_steps, args.model_steps, args.top) < 1 or args.model_recordings < 0:
        print("profile_loop: --scenes, --max-steps, --model-steps and --top must be at least 1",
              file=sys.stderr)
        return 2
    profile = not args.no_profile
    walls: dict[str, float] = {}
    profs: dict[str, cProfile.Profile | None] = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        episodes, walls["episodes"], profs["episodes"] = _profiled(
            profile, lambda: run_episodes(args.scenes, args.max_steps, args.seed, methods, out))
        paths = [out / r["mcap"] for r in episodes if r["steps"] > 0]
        cf, walls["counterfactual"], profs["counterfactual"] = _profiled(
            profile, lambda: run_counterfactual(paths, methods))
        model_method = "best-segmentation" if "best-segmentation" in methods else methods[0]
        starts = [out / r["mcap"] for r in episodes if r["task"] == "search"
                  and r["method"] == model_method and r["steps"] > 0][:args.model_recordings]
        model, walls["model protocol"], profs["model protocol"] = _profiled(
            profile, lambda: run_model(starts, methods, args.seed, args.model_steps))
        parts = decision_parts(paths)
    stages = stage_table(episodes, walls)
    functions: dict[str, Any] = {}
    if profile:
        merged: pstats.Stats | None = None
        for phase in PHASES:
            prof = profs[phase]
            assert prof is not None
            st = pstats.Stats(prof)
            functions[phase] = function_tables(st, args.top)
            merged = st if merged is None else merged.add(prof)
        assert merged is not None
        functions = {"all": function_tables(merged, args.top), **functions}
    prov = provenance.current()
    report = {
        "settings": {"scenes": args.scenes, "max_steps": args.max_steps, "seed": args.seed,
                     "methods": list(methods), "suites": SUITES,
                     "model_recordings": len(starts), "model_steps": args.model_steps,
                     "model_start_method": model_method, "resolution": "640x480",
                     "profile": profile, "quick": args.quick, "top": args.top},
        "git_commit": prov.get("git_commit", ""), "git_dirty": prov.get("git_dirty"),
        "packages": prov.get("packages", {}), "python": platform.python_version(),
        "cpu": prov.get("cpu", ""), "load_average": _load(),
        "phase_wall_s": walls, "total_s": sum(v["seconds"] for v in stages.values()),
        "stages": stages, "per_method": per_step_by_method(episodes, cf),
        "decision_parts": parts,
        "functions": functions, "episodes": episodes, "counterfactual": cf, "model": model,
    }
    _print(report, args.top)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "profile_loop.json"
    path.write_text(json.dumps(report, indent=2))
    print(f"\nwrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
