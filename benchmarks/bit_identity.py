"""Bit-identity check for refactors: record a small fresh batch, an imported real session and the
counterfactual tables with one code tree, then compare two such output folders.

    python benchmarks/bit_identity.py record OUT [--bag BAG]   # with PYTHONPATH at the code tree
    python benchmarks/bit_identity.py compare BASE NEW          # exit 0 iff identical

MCAP files must be byte-identical; counterfactual tables equal in every column except the
wall-time ``decide_s``. Rerun .rrd files are not compared: they carry random chunk and
recording ids. Writes benchmarks/results/bit_identity.json on ``compare``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = sorted((ROOT / "datasets" / "episodes").glob("*.mcap"))
TOPICS = ["--rgb", "/camera/rgb/image_raw", "--depth", "/camera/depth_registered/image_raw",
          "--info", "/camera/rgb/camera_info", "--labels", "/ground_truth/instance_labels"]
TIMING_COLUMNS = {"decide_s"}


def _cli(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "objcomp_replay", *args], check=True)


def record(out: Path, bag: Path | None) -> None:
    """The fresh 4-method batches (1 scene, 3 steps per task), an import and the tables."""
    for task in ("search", "clearing"):
        _cli("simulate", "--task", task, "--method", "all", "--scenes", "1", "--seed", "0",
             "--max-steps", "3", "--out", str(out / task), "--quiet")
    episodes = list(SAMPLES) + [out / "search" / "search_pomdp-hallucination_search-v1_000_s0.mcap"]
    if bag is not None:
        imported = out / "bag" / "ros1.mcap"
        _cli("import-bag", str(bag), *TOPICS, "--out", str(imported), "--samples", "400",
             "--seed", "7", "--no-table", "--quiet")
        episodes.append(imported)
    for ep in episodes:
        _cli("counterfactual", str(ep), "--methods", "all",
             "--out", str(out / "counterfactual" / f"{ep.parent.name}_{ep.stem}.parquet"))


def compare(base: Path, new: Path) -> dict[str, object]:
    """Every MCAP and counterfactual table under ``base`` against its twin under ``new``."""
    report: dict[str, object] = {"mcap": {}, "counterfactual": {}}
    for a in sorted(base.rglob("*.mcap")):
        b = new / a.relative_to(base)
        report["mcap"][str(a.relative_to(base))] = b.exists() and a.read_bytes() == b.read_bytes()
    for a in sorted(base.rglob("*.parquet")):
        if a.name == "episodes.parquet":
            continue
        b = new / a.relative_to(base)
        ok = b.exists()
        if ok:
            ta, tb = pd.read_parquet(a), pd.read_parquet(b)
            cols = [c for c in ta.columns if c not in TIMING_COLUMNS]
            ok = list(ta.columns) == list(tb.columns) and ta[cols].equals(tb[cols])
        report["counterfactual"][str(a.relative_to(base))] = ok
    report["identical"] = all(report["mcap"].values()) and all(report["counterfactual"].values())
    return report


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("out", type=Path)
    r.add_argument("--bag", type=Path, default=None)
    c = sub.add_parser("compare")
    c.add_argument("base", type=Path)
    c.add_argument("new", type=Path)
    args = ap.parse_args()
    if args.cmd == "record":
        record(args.out, args.bag)
        return 0
    report = compare(args.base, args.new)
    for kind in ("mcap", "counterfactual"):
        for name, ok in report[kind].items():
            print(f"{'same' if ok else 'DIFFERS'}  {kind:14s} {name}")
    n = len(report["mcap"]) + len(report["counterfactual"])
    print(f"{sum(report['mcap'].values()) + sum(report['counterfactual'].values())}/{n} "
          f"identical")
    results = ROOT / "benchmarks" / "results"
    results.mkdir(parents=True, exist_ok=True)
    (results / "bit_identity.json").write_text(json.dumps(report, indent=2))
    return 0 if report["identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
