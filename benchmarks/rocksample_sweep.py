"""RockSample(7, 8) returns of PPGI settings on *training* seeds, without a clock.

The evaluation in ``ppgi_bench.py`` runs at 1 s per step on seeds 1000+, so its plans depend on
the machine. Settings are compared here instead, on seeds below 1000 and with a fixed number of
improvement passes per step, so that every figure is a function of the settings and seeds only
(re-runs are bit for bit) and nothing is chosen on the evaluation seeds. Printed per setting: the
mean discounted return, its standard error, and the paired difference to the first setting on
the same seeds (same true rocks, same environment noise).

    .venv/bin/python benchmarks/rocksample_sweep.py --seeds 0-9 \\
        --settings "10,6,100,25;10,6,100,25,exit;10,6,100,25,mdp"

A setting is ``horizon,width,particles,passes`` with optional flags for the value beyond the
horizon, ``exit`` (driving east, ``RockSampleExitLeaf``), ``mdp`` (the fully observable value,
``RockSampleMDPLeaf``) or ``rollout`` (the solver's generic random rollouts), and ``cold`` (no warm
start between steps). Without a flag nothing beyond the horizon counts.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from objcomp_replay.planning.ppgi.settings import PPGISettings
from objcomp_replay.planning.problems.rocksample_episode import (
    STANDARD_DISCOUNT,
    RockSampleSettings,
    run_episode,
)

OUT = Path(__file__).resolve().parent / "results" / "rocksample_sweep.json"
FIRST_EVALUATION_SEED = 1000  # ppgi_bench.py evaluates on seeds from here on


def parse_setting(text: str) -> tuple[str, RockSampleSettings]:
    parts = [p.strip() for p in text.split(",") if p.strip()]
    h, w, p, it = (int(v) for v in parts[:4])
    flags = set(parts[4:])
    unknown = flags - {"exit", "mdp", "rollout", "cold"}
    if unknown:
        raise SystemExit(f"rocksample_sweep: unknown flag(s) {sorted(unknown)} in {text!r}")
    ppgi = PPGISettings(horizon=h, width=w, n_particles=p, iterations=it, discount=STANDARD_DISCOUNT)
    return text.strip(), RockSampleSettings(ppgi, warm_start="cold" not in flags,
                                            leaf=next((f for f in ("mdp", "exit", "rollout") if f in flags), "none"))


def parse_seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = (int(v) for v in text.split("-"))
        seeds = list(range(lo, hi + 1))
    else:
        seeds = [int(v) for v in text.split(",")]
    if max(seeds) >= FIRST_EVALUATION_SEED:
        raise SystemExit(f"rocksample_sweep: seeds from {FIRST_EVALUATION_SEED} on are the evaluation's")
    return seeds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0-9", help="training seeds: 'a-b' or a comma list (< 1000)")
    ap.add_argument("--settings", default="10,6,100,25;10,6,100,25,exit;10,6,100,25,mdp",
                    help="semicolon-separated horizon,width,particles,passes[,exit|,mdp][,cold]")
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    settings = [parse_setting(s) for s in args.settings.split(";") if s.strip()]
    out: dict[str, dict] = {}
    for name, st in settings:
        returns, t0 = [], time.perf_counter()
        for seed in seeds:
            returns.append(run_episode(st, seed=seed).discounted_return)
        x = np.array(returns)
        out[name] = {"returns": x.tolist(), "mean": float(x.mean()),
                     "se": float(x.std(ddof=1) / np.sqrt(x.size)) if x.size > 1 else float("nan"),
                     "seconds": time.perf_counter() - t0}
        line = f"  {name:28s} mean return {x.mean():6.2f} +- {out[name]['se']:.2f}"
        if name != settings[0][0]:
            d = x - np.array(out[settings[0][0]]["returns"])
            se = d.std(ddof=1) / np.sqrt(d.size) if d.size > 1 else float("nan")
            out[name]["minus_first"] = {"mean": float(d.mean()), "se": float(se)}
            line += f"   vs {settings[0][0]}: {d.mean():+6.2f} +- {se:.2f} (paired)"
        print(line + f"   ({out[name]['seconds']:.0f} s)", flush=True)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"seeds": seeds, "settings": out}, indent=2))
    print(f"wrote {OUT.name}")


if __name__ == "__main__":
    main()
