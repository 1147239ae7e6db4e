"""Time from `make demo`'s start (after installing) to the first recorded decision, on a fresh clone.

Goal (issue 26): under 30 s. A new user's first wait: `make demo` on a fresh clone used to sit at
"0/4 episodes" for minutes while numba compiled inside the first step. Now `make setup` compiles
the kernels into their cache (``python -m objcomp_replay.kernels``), so the demo starts with them.

What is measured, on a fresh ``git clone`` of this checkout's HEAD (no ``__pycache__``, so no
numba cache):

1. install: the kernel warm-up `make setup` runs (its time is printed, not part of the figure);
   the Python packages are taken from the running interpreter, with the clone first on the path;
2. the figure: `objcomp-replay demo --out demo-output` (what `make demo` runs once set up) is
   started, and the output folder is polled until an episode recording holds one complete step
   (its decision, with the frame, percept and belief before it, is on disk), as the reader sees
   it; then the demo is stopped.

``--cold`` skips step 1, to show the wait that the warm-up removes. The machine's load is printed:
on a shared machine the figure is an upper bound of an idle one.

    .venv/bin/python benchmarks/first_decision.py [--cold] [--keep]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TARGET_S = 30.0


def _complete_steps(path: Path) -> int:
    from objcomp_replay.errors import RecordingError
    from objcomp_replay.replay.reader import EpisodeReader

    try:
        return EpisodeReader(path).n_steps
    except (RecordingError, OSError):
        return 0


def _first_decision(out: Path, proc: subprocess.Popen, timeout: float) -> tuple[float, Path]:
    """Seconds until a recording under ``out`` (staged or placed) has a complete step."""
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        if proc.poll() is not None:
            raise SystemExit(f"demo ended before a decision was recorded: {proc.communicate()}")
        for path in sorted(out.rglob("*.mcap")) if out.is_dir() else []:
            if _complete_steps(path) >= 1:
                return time.perf_counter() - t0, path
        time.sleep(0.2)
    raise SystemExit(f"no decision recorded within {timeout} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cold", action="store_true", help="skip the set-up's kernel warm-up")
    ap.add_argument("--keep", action="store_true", help="keep the clone (its path is printed)")
    ap.add_argument("--timeout", type=float, default=1800.0)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="objcomp-fresh-clone-"))
    clone = root / "objcomp-replay"
    subprocess.run(["git", "clone", "--quiet", str(REPO), str(clone)], check=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CACHE")}
    env.update(PYTHONPATH=str(clone), MPLBACKEND="Agg")
    try:
        warm_up_s = None
        if not args.cold:
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "objcomp_replay.kernels"], cwd=clone, env=env,
                           check=True)
            warm_up_s = time.perf_counter() - t
        out = clone / "demo-output"
        t = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", "objcomp_replay", "demo", "--out",
                                 str(out)], cwd=clone, env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            seconds, path = _first_decision(out, proc, args.timeout)
            seconds = time.perf_counter() - t  # from the start of the command, not of polling
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGINT)
            try:
                _, stderr = proc.communicate(timeout=300)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                _, stderr = proc.communicate()
        notice = "preparing the numba kernels" in (stderr or "")
        load = os.getloadavg()
        result = {"first_decision_s": round(seconds, 2), "target_s": TARGET_S,
                  "under_target": seconds < TARGET_S,
                  "kernel_warm_up_s": None if warm_up_s is None else round(warm_up_s, 2),
                  "cold": args.cold, "compile_notice_printed": notice,
                  "first_recording": path.name, "cores": os.cpu_count(),
                  "load_average_1_5_15": [round(v, 2) for v in load]}
        print(f"fresh clone{' (no kernel warm-up)' if args.cold else ''}: first recorded "
              f"decision {seconds:.1f} s after `demo` started (goal < {TARGET_S:.0f} s)"
              + (f"; set-up kernel warm-up took {warm_up_s:.1f} s" if warm_up_s else "")
              + f"; load average {load[0]:.1f} on {os.cpu_count()} cores")
        args.out.mkdir(parents=True, exist_ok=True)
        name = "first_decision_cold.json" if args.cold else "first_decision.json"
        (args.out / name).write_text(json.dumps(result, indent=2) + "\n")
    finally:
        if args.keep:
            print(f"clone kept at {clone}")
        else:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
