"""Compiling the numba kernels is a stage of its own (issue 26, item 4).

Each test runs in a fresh interpreter, since a kernel compiled once stays compiled in a process:
only a new process shows what the warm-up covers and what a first run costs.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "datasets" / "episodes" / "search_pomdp-hallucination_search-v1_000_s0.mcap"


def _python(code: str, *, env: dict[str, str] | None = None, timeout: float = 900
            ) -> subprocess.CompletedProcess:
    full = dict(os.environ, PYTHONPATH=str(REPO), NUMBA_NUM_THREADS="1", **(env or {}))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=full, timeout=timeout, cwd=REPO)


@pytest.mark.slow
def test_a_real_step_after_the_warm_up_compiles_nothing_new():
    """The synthetic warm-up gives every kernel the signatures a recorded step needs: belief
    re-sampled (with and without hallucination, with the recorded grasp history) and every
    method's decision on two steps of a real recording."""
    code = f"""
import json
from pathlib import Path
from objcomp_replay import kernels
from objcomp_replay.replay.counterfactual import step_rows
from objcomp_replay.replay.reader import EpisodeReader
from objcomp_replay.methods import builtin_names
METHODS = builtin_names()
kernels.compile_kernels()
before = kernels.signatures()
reader = EpisodeReader(Path({str(SAMPLE)!r}))
records = list(reader.steps())[:2]
assert records[1].history, "step 1 carries a grasp history"
for record in records:
    step_rows(record, reader.config, list(METHODS), resample={{"n_samples": 300, "n_ess": 30}})
after = kernels.signatures()
print(json.dumps({{"before": before, "after": after}}))
"""
    got = _python(code)
    assert got.returncode == 0, got.stderr
    result = json.loads(got.stdout.strip().splitlines()[-1])
    new = {k: (result["before"].get(k), v) for k, v in result["after"].items()
           if v != result["before"].get(k)}
    assert not new, f"compiled during a real step after the warm-up: {new}"
    assert sum(result["before"].values()) >= 8  # the entry kernels of belief and planning


@pytest.mark.slow
@pytest.mark.timeout(5400)  # two episodes and a verify, one of them compiling every kernel
def test_a_cold_compile_is_the_compile_stage_not_step_0_and_changes_no_result(tmp_path):
    """With an empty numba cache: the notice is printed, the compile time is the episode's
    ``compile`` stage and step 0's belief and decision times are ordinary; the recording verifies
    in another process that loads the cached kernels, and its decisions equal those of the same
    episode run with the warm cache."""
    run = """
import json, sys
from pathlib import Path
from objcomp_replay.sim.runner import make_config, run_episode
from objcomp_replay.replay.reader import EpisodeReader
config = make_config("search", "pomdp", 0, 0, suite="search-v1", max_steps=2, width=320,
                     height=240)
res = run_episode(config, Path(sys.argv[1]), rrd=False)
steps = list(EpisodeReader(res.mcap_path).steps())
print(json.dumps({"compile": res.timings["compile"],
                  "step0": {k: steps[0].timings[k] for k in ("belief", "decide")},
                  "actions": [s.decision.action.label for s in steps],
                  "values": [s.decision.value for s in steps], "mcap": str(res.mcap_path)}))
"""
    cache = tmp_path / "numba-cache"
    cold = _python(f"import sys; sys.argv = ['x', {str(tmp_path / 'cold')!r}]\n" + run,
                   env={"NUMBA_CACHE_DIR": str(cache)}, timeout=1800)
    assert cold.returncode == 0, cold.stderr
    assert "preparing the numba kernels" in cold.stderr
    c = json.loads(cold.stdout.strip().splitlines()[-1])
    step0 = c["step0"]["belief"] + c["step0"]["decide"]
    assert c["compile"] > 3 * step0, c  # the minute of compiling is not in step 0
    warm = _python(f"import sys; sys.argv = ['x', {str(tmp_path / 'warm')!r}]\n" + run,
                   env={"NUMBA_CACHE_DIR": str(cache)}, timeout=1800)
    assert warm.returncode == 0, warm.stderr
    w = json.loads(warm.stdout.strip().splitlines()[-1])
    assert w["compile"] < c["compile"] / 3, (w["compile"], c["compile"])  # loaded, not compiled
    assert (w["actions"], w["values"]) == (c["actions"], c["values"])
    verify = subprocess.run([sys.executable, "-m", "objcomp_replay", "verify", c["mcap"],
                             "--no-perception"], capture_output=True, text=True, timeout=1800,
                            env=dict(os.environ, PYTHONPATH=str(REPO),
                                     NUMBA_CACHE_DIR=str(cache)))
    assert verify.returncode == 0, verify.stdout + verify.stderr
