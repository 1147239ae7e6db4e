"""The researcher's loop, this tree against an earlier commit in the same run (issue 37).

Runs the registered experiments' own command (``objcomp-replay reproduce``) on a few scenes with
two code trees -- this checkout and a temporary worktree at ``--base`` (default ``HEAD~1``) --
alternately, so both meet the same machine load, and prints for each workload the wall time of
each tree and their ratio (this tree / base), the median over ``--repeats``. The workloads:

- ``search-model``: recording the initial scenes and every method's model rollouts;
- ``search-physics``: the physics episodes of every method and the counterfactual phase (the
  registered command, counterfactual decisions included);

both on 2 workers. The trees must agree: every run's ``episodes.csv`` is compared with the
base's, provenance and wall-clock columns aside (``git_*``, package versions, ``cpu``,
``time_*_s``), and the counterfactual table likewise (``decide_s`` aside), and this tree's
episodes against the committed registered run at seed 0 (``results/<workload>-seed0``, the
episodes both hold); a difference is printed and makes the exit status 1. Each tree's numba kernels are compiled into its cache
before the first timed run. Writes ``benchmarks/results/loop_speed.json``.

    .venv/bin/python benchmarks/loop_speed.py [--base REV] [--scenes 4] [--repeats 1]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "loop_speed.json"
WORKLOADS = ("search-model", "search-physics")
#: columns that differ between two trees or two runs by definition (provenance, wall clock)
VOLATILE = {"git_commit", "git_tree", "pybullet_version", "numpy_version", "numba_version",
            "scipy_version", "cpu", "decide_s"}


def _env(tree: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    env["MPLBACKEND"] = "Agg"
    return env


def _run(tree: Path, workload: str, scenes: int, out: Path) -> float:
    """Wall seconds of one ``reproduce`` run of ``workload`` with the code of ``tree``."""
    cmd = [sys.executable, "-m", "objcomp_replay", "reproduce", "--experiment", workload,
           "--scenes", str(scenes), "--workers", "2", "--out", str(out), "--quiet"]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, env=_env(tree), cwd=tree, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def _table(path: Path) -> pd.DataFrame:
    df = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    keep = [c for c in df.columns if c not in VOLATILE and not (c.startswith("time_") and c.endswith("_s"))]
    return df[keep].sort_values(list(df.columns[:1])).reset_index(drop=True)


def _differences(base: Path, new: Path) -> list[str]:
    """Tables of two runs' output folders that differ (beyond provenance and wall clock)."""
    out = []
    names = sorted({p.relative_to(base) for p in base.rglob("*") if p.suffix in (".csv", ".parquet")
                    and p.name != "episodes.parquet"})
    for rel in names:
        if not (new / rel).is_file():
            out.append(f"{rel}: missing in this tree's run")
            continue
        a, b = _table(base / rel), _table(new / rel)
        if list(a.columns) != list(b.columns) or not a.equals(b):
            out.append(f"{rel}: differs")
    return out


def _against_committed(workload: str, run: Path) -> tuple[int, int, str] | None:
    """This tree's episodes against the committed registered run of the workload at seed 0
    (``results/<workload>-seed0/episodes.csv``), row by row for the episodes both hold; None
    when no such folder is committed."""
    committed = ROOT / "results" / f"{workload}-seed0" / "episodes.csv"
    if not committed.is_file():
        return None
    ours = _table(run / "episodes.csv").set_index("episode")
    theirs = _table(committed).set_index("episode")
    common = ours.index.intersection(theirs.index)
    cols = [c for c in ours.columns if c in theirs.columns and c not in ("mcap", "rrd")]
    same = sum(ours.loc[e, cols].equals(theirs.loc[e, cols]) for e in common)
    return same, len(common), (f"{same} of {len(common)} episodes identical to "
                               f"results/{workload}-seed0 (of {len(ours)} run)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="HEAD~1", help="git revision to compare with (default HEAD~1)")
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--workloads", default=",".join(WORKLOADS))
    args = ap.parse_args()
    workloads = [w for w in args.workloads.split(",") if w]
    base_rev = subprocess.run(["git", "rev-parse", args.base], cwd=ROOT, check=True,
                              capture_output=True, text=True).stdout.strip()
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, check=True,
                          capture_output=True, text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip())
    scratch = Path(tempfile.mkdtemp(prefix="loop_speed_"))
    base_tree = scratch / "base"
    subprocess.run(["git", "worktree", "add", "--detach", str(base_tree), base_rev], cwd=ROOT,
                   check=True, capture_output=True)
    shared = ROOT.parent / "shared"
    if shared.is_dir() and not (scratch / "shared").exists():
        (scratch / "shared").symlink_to(shared)  # the base tree's ../shared, as this tree's
    trees = {"base": base_tree, "this": ROOT}
    times: dict[str, dict[str, list[float]]] = {w: {"base": [], "this": []} for w in workloads}
    problems: list[str] = []
    committed: dict[str, str] = {}
    try:
        for name, tree in trees.items():
            subprocess.run([sys.executable, "-m", "objcomp_replay.kernels"], env=_env(tree), cwd=tree,
                           check=True, stdout=subprocess.DEVNULL)
        for r in range(args.repeats):
            for w in workloads:
                order = ("base", "this") if r % 2 == 0 else ("this", "base")
                outs = {}
                for name in order:
                    outs[name] = scratch / f"{w}-{name}-{r}"
                    times[w][name].append(_run(trees[name], w, args.scenes, outs[name]))
                    print(f"{w:15s} {name:4s} run {r}: {times[w][name][-1]:7.1f} s", flush=True)
                problems += [f"{w}: {d}" for d in _differences(outs["base"], outs["this"])]
                found = _against_committed(w, outs["this"])
                if found is not None:
                    same, common, committed[w] = found
                    print(f"{w:15s} {committed[w]}", flush=True)
                    if same != common:
                        problems.append(f"{w}: {committed[w]}")
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", str(base_tree)], cwd=ROOT,
                       capture_output=True)
        shutil.rmtree(scratch, ignore_errors=True)
    rows = {}
    print(f"\n{'workload':15s} {'base s':>8s} {'this s':>8s} {'ratio':>6s}   "
          f"(median of {args.repeats}; {args.scenes} scenes, 2 workers)")
    for w in workloads:
        b, t = statistics.median(times[w]["base"]), statistics.median(times[w]["this"])
        rows[w] = {"base_s": b, "this_s": t, "ratio": t / b, "runs": times[w]}
        print(f"{w:15s} {b:8.1f} {t:8.1f} {t / b:6.3f}")
    print("tables identical to the base's" if not problems else "DIFFERENCES:\n  " + "\n  ".join(problems))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps({"base": base_rev, "commit": head, "dirty": dirty,
                               "scenes": args.scenes, "repeats": args.repeats,
                               "load_average": os.getloadavg(), "workloads": rows,
                               "identical": not problems, "differences": problems,
                               "against_committed": committed}, indent=2) + "\n")
    print(f"wrote {OUT.relative_to(ROOT)}")
    return 0 if not problems else 1


if __name__ == "__main__":
    raise SystemExit(main())
