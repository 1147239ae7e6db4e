"""Recording cost per step: MCAP and Rerun write time and bytes, MCAP read time, at 640x480.

Baseline measured in the same run: pickling the same StepRecords (protocol 5) to a file, the
cheapest exact serialisation Python offers, so the ratios show what the ROS 2 encodings, zstd
chunks and per-step flushes cost. Issue 6's target is recording under 10% of a ~4 s step.
Steps are the seeded synthetic records of the tests (30 patches, ~50 compositions, 10 candidates).
"""

from __future__ import annotations

import json
import pickle
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from recording_fixtures import make_config, make_step  # noqa: E402

from objcomp_replay.replay import EpisodeReader  # noqa: E402
from recorders import McapEpisodeWriter, RerunEpisodeWriter  # noqa: E402

N_STEPS = 6
REPEATS = 3


def _best(fn, repeats: int = REPEATS) -> float:
    """Best of ``repeats`` wall times (the machine is shared; the minimum is the least noisy)."""
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> dict:
    steps = [make_step(s, seed=21) for s in range(N_STEPS)]
    config = make_config(seed=21)
    out: dict = {"n_steps": N_STEPS, "resolution": "640x480"}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)

        def pickle_all() -> None:
            with open(tmp / "steps.pkl", "wb") as f:
                for s in steps:
                    pickle.dump(s, f, protocol=5)

        def mcap_all() -> None:
            with McapEpisodeWriter(tmp / "e.mcap", config) as w:
                for s in steps:
                    w.write_step(s)
                w.write_summary({"n": N_STEPS})

        def rrd_all(quality: int | None) -> None:
            with RerunEpisodeWriter(tmp / f"e{quality}.rrd", config, jpeg_quality=quality) as w:
                for s in steps:
                    w.write_step(s)

        def read_all() -> None:
            assert sum(1 for _ in EpisodeReader(tmp / "e.mcap").steps()) == N_STEPS

        base = _best(pickle_all) / N_STEPS
        mcap = _best(mcap_all) / N_STEPS
        rrd = _best(lambda: rrd_all(None)) / N_STEPS
        rrd_jpeg = _best(lambda: rrd_all(90)) / N_STEPS
        read = _best(read_all) / N_STEPS
        sizes = {
            "pickle": (tmp / "steps.pkl").stat().st_size / N_STEPS,
            "mcap": (tmp / "e.mcap").stat().st_size / N_STEPS,
            "rrd": (tmp / "eNone.rrd").stat().st_size / N_STEPS,
            "rrd_jpeg90": (tmp / "e90.rrd").stat().st_size / N_STEPS,
        }
    out.update({
        "pickle_write_s_per_step": base, "mcap_write_s_per_step": mcap,
        "rrd_write_s_per_step": rrd, "rrd_jpeg90_write_s_per_step": rrd_jpeg,
        "mcap_read_s_per_step": read,
        "bytes_per_step": sizes,
        "mcap_write_vs_pickle": mcap / base, "mcap_bytes_vs_pickle": sizes["mcap"] / sizes["pickle"],
        "record_share_of_4s_step": (mcap + rrd) / 4.0,
    })
    print(f"{N_STEPS} steps at 640x480, best of {REPEATS}; baseline: pickle protocol 5")
    print(f"{'':<22}{'s/step':>10}{'MB/step':>10}{'vs pickle':>11}")
    print(f"{'pickle (baseline)':<22}{base:>10.4f}{sizes['pickle'] / 1e6:>10.2f}{1.0:>10.2f}x")
    print(f"{'mcap write':<22}{mcap:>10.4f}{sizes['mcap'] / 1e6:>10.2f}{mcap / base:>10.2f}x"
          f"  (bytes {sizes['mcap'] / sizes['pickle']:.2f}x)")
    print(f"{'mcap read (exact)':<22}{read:>10.4f}{'':>10}{read / base:>10.2f}x")
    print(f"{'rrd write':<22}{rrd:>10.4f}{sizes['rrd'] / 1e6:>10.2f}{rrd / base:>10.2f}x")
    print(f"{'rrd write, jpeg 90':<22}{rrd_jpeg:>10.4f}{sizes['rrd_jpeg90'] / 1e6:>10.2f}"
          f"{rrd_jpeg / base:>10.2f}x")
    print(f"mcap + rrd per step = {100 * out['record_share_of_4s_step']:.1f}% of a 4 s step "
          f"(target < 10%)")
    results = ROOT / "benchmarks" / "results"
    results.mkdir(parents=True, exist_ok=True)
    (results / "recorders_bench.json").write_text(json.dumps(out, indent=2, default=float))
    return out


if __name__ == "__main__":
    main()
