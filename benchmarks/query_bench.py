"""Query API benchmark: loading a folder of recordings into tables, one process vs several.

Copies the sample episode of datasets/episodes/ N times into a temporary folder (a stand-in for a
results folder of N recordings), then times in the same run
  - ``Recordings(folder).episodes`` (config, lineage and summary only),
  - the first per-step table (every recording decoded once) with 1 and with W worker processes,
and prints steps per second and the speed-up of W workers over one (the baseline). Worker start
and imports are included: that is what a notebook user pays (about 3-5 s per spawned worker
here, so workers pay only for folders whose decoding takes longer than that per worker). The
load average is recorded with the figures: on a shared, oversubscribed machine two workers get
no second core. The tables of both runs must be
equal, or the benchmark fails. Figures are printed and written to benchmarks/results/query_bench.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import pandas as pd  # noqa: E402

from objcomp_replay.replay.query import COLUMNS, Recordings  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--copies", type=int, default=12, help="recordings in the folder")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--source", type=Path, default=None,
                    help="recording to copy (default: the sample episode, 320x240, 3 steps)")
    args = ap.parse_args()
    sample = args.source or min((HERE.parent / "datasets" / "episodes").glob("*.mcap"))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for i in range(args.copies):
            shutil.copy(sample, folder / f"copy{i:03d}.mcap")
        t = time.perf_counter()
        one = Recordings(folder, workers=1)
        episodes_s = (one.episodes, time.perf_counter() - t)[1]
        t = time.perf_counter()
        steps = one.steps
        one_s = time.perf_counter() - t
        many = Recordings(folder, workers=args.workers)
        t = time.perf_counter()
        _ = many.steps
        many_s = time.perf_counter() - t
        for name in COLUMNS:
            if name != "episodes":
                pd.testing.assert_frame_equal(one.table(name), many.table(name))
    n_steps = len(steps)
    result = {
        "source": sample.name, "source_bytes": sample.stat().st_size,
        "recordings": args.copies, "steps": n_steps, "workers": args.workers,
        "episodes_table_s": round(episodes_s, 3),
        "step_tables_1_worker_s": round(one_s, 3),
        f"step_tables_{args.workers}_workers_s": round(many_s, 3),
        "steps_per_s_1_worker": round(n_steps / one_s, 1),
        f"steps_per_s_{args.workers}_workers": round(n_steps / many_s, 1),
        "speedup": round(one_s / many_s, 2),
        "cpu_count": os.cpu_count(), "load_average_1min": round(os.getloadavg()[0], 1),
        "python": platform.python_version(),
    }
    print(f"{args.copies} recordings, {n_steps} steps: episodes table {episodes_s:.2f} s; "
          f"all per-step tables {one_s:.2f} s with 1 worker ({n_steps / one_s:.0f} steps/s), "
          f"{many_s:.2f} s with {args.workers} ({n_steps / many_s:.0f} steps/s): "
          f"speed-up x{one_s / many_s:.2f} over one worker "
          f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs)")
    out = HERE / "results" / "query_bench.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"written {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
