"""Ctrl-C keeps the episode in progress (issue 26, item 2).

A real ``objcomp-replay simulate`` process gets SIGINT after its first steps are on disk; the
episode it was running must come out of the staging folder closed, with every complete step,
a summary marked interrupted, a row in the episodes table and a row from ``index``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from objcomp_replay.execution.jobs import STAGING_PREFIX
from recorders.topics import TOPIC_STEP_END, TOPIC_SUMMARY

# each test drives a real simulate process to its first recorded step and then Ctrl-C's it
# (10-40 s each); the quick loop keeps the in-process interrupt of tests/test_promises.py
pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
STEPS_BEFORE_CTRL_C = 1  # early, so the episode is surely still running when Ctrl-C comes


def _complete_steps(path: Path) -> int:
    """Complete steps of a recording that is still being written (0 while unreadable)."""
    from objcomp_replay.errors import RecordingError
    from objcomp_replay.replay.reader import EpisodeReader

    try:
        return EpisodeReader(path).n_steps
    except (RecordingError, OSError):
        return 0


def _wait_for_steps(folder: Path, proc: subprocess.Popen, n: int, timeout: float) -> Path:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, f"simulate ended before step {n}: {proc.communicate()}"
        for path in folder.glob(f"{STAGING_PREFIX}*/*.mcap"):
            if _complete_steps(path) >= n:
                return path
        time.sleep(0.5)
    proc.kill()
    pytest.fail(f"no staged recording reached {n} complete steps in {timeout} s")


@pytest.mark.timeout(3600)
@pytest.mark.parametrize("group", [False, True], ids=["sigint-to-process", "ctrl-c-to-group"])
def test_ctrl_c_keeps_the_episode_in_progress(tmp_path: Path, group: bool) -> None:
    out = tmp_path / "o"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "objcomp_replay", "simulate", "--task", "clearing",
           "--method", "max-utility", "--scenes", "1", "--max-steps", "12", "--quiet",
           "--resolution", "320x240", "--out", str(out)]
    # a terminal's Ctrl-C signals the whole foreground process group; kill -INT only the process
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=tmp_path, start_new_session=group)
    staged = _wait_for_steps(out, proc, STEPS_BEFORE_CTRL_C, timeout=600)
    assert proc.poll() is None, "the episode ended before Ctrl-C could be sent (test too slow)"
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    try:  # closing, moving and indexing take seconds; minutes on a machine shared 15 times over
        stdout, stderr = proc.communicate(timeout=900)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"simulate did not end after Ctrl-C: {proc.communicate()}")
    assert proc.returncode == 130, (stdout, stderr)
    lines = [ln for ln in stderr.strip().splitlines()  # a busy machine's kernel-loading note
             if not ln.startswith("objcomp-replay: preparing the numba kernels")]
    assert len(lines) == 1 and lines[0].startswith("objcomp-replay: interrupted"), stderr
    kept = out / staged.name
    assert str(kept) in lines[0] and "marked interrupted" in lines[0]

    # out of staging: nothing left in DIR/.incoming-*, the .rrd came home beside the .mcap
    assert not list(out.glob(f"{STAGING_PREFIX}*"))
    assert kept.is_file() and kept.with_suffix(".rrd").is_file()

    # the project's reader: closed, every complete step readable, summary marked interrupted
    from objcomp_replay.replay.reader import EpisodeReader

    reader = EpisodeReader(kept)
    assert reader.interrupted and "KeyboardInterrupt" in str(reader.summary["interrupted"])
    assert reader.n_steps >= STEPS_BEFORE_CTRL_C
    steps = list(reader.steps())
    assert [s.step for s in steps] == list(range(reader.n_steps))
    assert all(s.decision is not None and s.outcome is not None for s in steps)
    assert not any("cut off" in p or "corrupt" in p for p in reader.problems), reader.problems

    # the mcap library: a finished file (footer, summary section) whose CRCs all check
    from mcap.reader import make_reader

    with open(kept, "rb") as f:
        mcap = make_reader(f, validate_crcs=True)
        assert mcap.get_summary() is not None
        topics = [ch.topic for _, ch, _ in mcap.iter_messages()]
    assert topics.count(TOPIC_SUMMARY) == 1
    assert topics.count(TOPIC_STEP_END) == reader.n_steps

    # the episodes table simulate left, and `index`, both list it as incomplete
    table = pd.read_parquet(out / "episodes.parquet")
    row = table.set_index("episode").loc[kept.stem]
    assert not row["complete"] and row["steps"] == reader.n_steps
    index = subprocess.run([sys.executable, "-m", "objcomp_replay", "index", str(out)],
                           capture_output=True, text=True, env=env, timeout=300)
    assert index.returncode == 2  # an incomplete recording: listed, flagged, exit 2
    assert f"incomplete  {kept.name}: " in index.stdout and "interrupted" in index.stdout
    indexed = pd.read_parquet(out / "episodes.parquet").set_index("episode").loc[kept.stem]
    assert not indexed["complete"] and indexed["mcap"] == kept.name
    assert indexed["steps"] == reader.n_steps


def _staged_running(folder: Path) -> set[str]:
    """Names of the staged recordings that have a complete step (episodes in progress)."""
    return {p.name for p in folder.glob(f"{STAGING_PREFIX}*/*.mcap") if _complete_steps(p) >= 1}


@pytest.mark.timeout(3600)
@pytest.mark.parametrize("group", [True, False], ids=["ctrl-c-to-group", "sigint-to-driver"])
def test_ctrl_c_with_two_workers_keeps_and_marks_every_episode_in_progress(tmp_path: Path,
                                                                            group: bool) -> None:
    """Two pool workers, more episodes than workers: Ctrl-C starts no further episode, both
    episodes in progress are kept with a row marked incomplete and named, exit 130, and
    ``compare`` says how many episodes it left out."""
    out = tmp_path / "o"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    cmd = [sys.executable, "-m", "objcomp_replay", "simulate", "--task", "clearing",
           "--method", "max-utility", "--scenes", "6", "--max-steps", "12", "--quiet",
           "--resolution", "320x240", "--workers", "2", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=tmp_path, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 900
    while len(_staged_running(out)) < 2:  # both workers are inside an episode
        assert proc.poll() is None, f"simulate ended early: {proc.communicate()}"
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail("two episodes never ran at the same time")
        time.sleep(0.5)
    started = {p.name for p in out.glob(f"{STAGING_PREFIX}*/*.mcap")} | \
        {p.name for p in out.glob("*.mcap")}
    if group:
        os.killpg(proc.pid, signal.SIGINT)
    else:
        proc.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    try:
        stdout, stderr = proc.communicate(timeout=900)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"simulate did not end after Ctrl-C: {proc.communicate()}")
    waited = time.monotonic() - t0
    assert proc.returncode == 130, (stdout, stderr)
    lines = [ln for ln in stderr.strip().splitlines()  # a busy machine's kernel-loading note
             if not ln.startswith("objcomp-replay: preparing the numba kernels")]
    assert len(lines) == 1 and lines[0].startswith("objcomp-replay: interrupted"), stderr

    recordings = {p.name for p in out.glob("*.mcap")}
    assert recordings <= started, f"episodes started after Ctrl-C: {recordings - started}"
    assert not list(out.glob(f"{STAGING_PREFIX}*"))
    table = pd.read_parquet(out / "episodes.parquet").set_index("episode")
    assert {f"{n[:-5]}" for n in recordings} == set(table.index), "a recording without a row"
    incomplete = table[~table["complete"].astype(bool)]
    assert len(incomplete) >= 2, table[["complete", "steps"]]
    for name in incomplete.index:
        assert f"kept {out / name}.mcap (" in lines[0] and "marked interrupted" in lines[0]
    print(f"exit 130 {waited:.1f} s after SIGINT; {len(recordings)} recordings, "
          f"{len(incomplete)} kept incomplete")

    compare = subprocess.run([sys.executable, "-m", "objcomp_replay", "compare", str(out)],
                             capture_output=True, text=True, env=env, timeout=600)
    if len(table) > len(incomplete):  # some finished: compared, the others named as left out
        assert compare.returncode == 2, compare.stderr
        assert compare.stdout.count("left out, its recording is incomplete") == len(incomplete)
        assert f"{len(incomplete)} recording(s) or row(s) left out" in compare.stderr
    else:
        assert compare.returncode == 2 and "no complete episode" in compare.stderr
