"""The README's promises, tested: nothing lost, nothing read silently.

* concurrent and successive `simulate` runs into one folder keep every episodes-table row;
* a batch killed with SIGKILL keeps the rows of its finished episodes, and `index` rebuilds the
  table from the recordings, flagging the one that was cut off;
* an episode interrupted in its loop (an exception, Ctrl-C) is closed as interrupted, `info` and
  `verify` say so and exit 2 after processing its complete steps;
* `branch` never reports an effect against an incomplete recording, `compare` never uses a
  damaged recording's timings without a word.

Episodes here are the smallest the CLI makes (one scene, one step, 320x240, no .rrd).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from objcomp_replay.cli import main
from tests.test_replay_damaged import step_end_offsets

TINY = ["--task", "search", "--method", "max-utility", "--max-steps", "1",
        "--resolution", "320x240", "--no-rrd", "--quiet"]


def _simulate(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "objcomp_replay", "simulate", *TINY,
                             "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _one_error_line(capsys, command: str) -> tuple[str, str]:
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1, cap.err
    assert err[0].startswith(f"objcomp-replay {command}: error:"), err[0]
    return cap.out, err[0]


@pytest.mark.slow
def test_concurrent_and_successive_simulate_runs_keep_every_row(tmp_path):
    out = tmp_path / "shared"
    runs = [_simulate(out, "--first", "0"), _simulate(out, "--first", "1")]
    for run in runs:
        _, err = run.communicate(timeout=600)
        assert run.returncode == 0, err
    table = pd.read_parquet(out / "episodes.parquet")
    assert sorted(table["scene"]) == [0, 1]
    after = _simulate(out, "--first", "2")
    _, err = after.communicate(timeout=600)
    assert after.returncode == 0, err
    table = pd.read_parquet(out / "episodes.parquet")
    assert sorted(table["scene"]) == [0, 1, 2]
    assert table["complete"].all()
    assert sorted(p.name for p in out.glob("*.row.json")) == sorted(
        f"{e}.row.json" for e in table["episode"])


def _complete_steps(path) -> int:
    """Complete steps of a recording still being written (0 while not even its first is)."""
    from objcomp_replay.errors import RecordingError
    from objcomp_replay.replay.reader import EpisodeReader

    try:
        return EpisodeReader(path).n_steps
    except (RecordingError, OSError):
        return 0


def _cut_off(path) -> bool:
    """Whether a recording ends early (its reader reports it cut off or damaged)."""
    from objcomp_replay.errors import RecordingError
    from objcomp_replay.replay.reader import EpisodeReader

    try:
        return EpisodeReader(path).truncated
    except (RecordingError, OSError):
        return False  # not even its first chunk: index names that differently


def _kill_mid_batch(out: Path) -> None:
    """Start a batch and SIGKILL it once one episode has finished and the next one has recorded a
    complete step (in its staging folder: an episode reaches its final name only when it ends)."""
    proc = _simulate(out, "--scenes", "4", "--max-steps", "3")
    deadline = time.monotonic() + 600
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            rows = list(out.glob("*.row.json")) if out.is_dir() else []
            if rows and any(_complete_steps(p) for p in out.glob(".incoming-*/*.mcap")):
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the batch finished before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=60)


@pytest.mark.slow
def test_sigkill_mid_batch_keeps_finished_rows_and_index_recovers_them(tmp_path, capsys):
    # The episode in progress can still end (its last step, or its method stopping) between the
    # check and the kill; then nothing is cut off and the batch is killed again from scratch.
    for attempt in range(3):
        out = tmp_path / f"killed{attempt}"
        _kill_mid_batch(out)
        rows = {p.name[:-len(".row.json")] for p in out.glob("*.row.json")}
        in_place = {p.stem: p for p in out.glob("*.mcap")}
        # only whole episodes in place: every row has its recording; a recording can reach its
        # final name a moment before its row is written (a kill in between leaves it without one,
        # whole, and index rebuilds its row from it), never cut off
        assert rows <= set(in_place)
        assert not any(_cut_off(in_place[e]) for e in set(in_place) - rows)
        assert all(_complete_steps(in_place[e]) for e in set(in_place) - rows)
        finished = set(in_place)
        staged = list(out.glob(".incoming-*/*.mcap"))
        recordings = finished | {p.stem for p in staged}
        # killed mid-episode: a staged recording that is cut off (one that had just closed but
        # not yet moved to its final name is whole, and index rightly says "left in staging" of
        # it, not "cut off": then kill again)
        if recordings > finished and any(_cut_off(p) for p in staged):
            break
    assert recordings > finished and any(_cut_off(p) for p in staged)
    # the table already holds every episode whose row was written (merged as each one ended)
    table = pd.read_parquet(out / "episodes.parquet")
    assert set(table["episode"]) == rows
    (out / "episodes.parquet").unlink()  # lose the table: the recordings alone rebuild it
    assert main(["index", str(out)]) == 2
    stdout, line = _one_error_line(capsys, "index")
    assert "incomplete" in line and "cut off" in line
    table = pd.read_parquet(out / "episodes.parquet").set_index("episode")
    assert set(table.index) == recordings
    assert table.loc[sorted(finished), "complete"].all()
    killed = sorted(recordings - finished)
    assert not table.loc[killed, "complete"].any()
    assert all("cut off" in p for p in table.loc[killed, "problems"])
    # compare uses the finished episodes, names the cut one, exits 2
    assert main(["compare", str(out)]) == 2
    stdout, line = _one_error_line(capsys, "compare")
    assert "reward per method" in stdout and killed[0] in line


def test_interrupted_episode_is_marked_and_replays_treat_it_as_incomplete(search_episode,
                                                                           tmp_path, capsys):
    from objcomp_replay.sim.runner import run_episode
    from objcomp_replay.replay.reader import EpisodeReader

    config = EpisodeReader(search_episode).config  # the small settings of the shared recording

    def stop(record) -> None:
        raise KeyboardInterrupt  # Ctrl-C after the first step was recorded

    with pytest.raises(KeyboardInterrupt):
        run_episode(config, tmp_path, rrd=False, on_step=stop)
    (path,) = tmp_path.glob("*.mcap")
    assert main(["info", str(path)]) == 2
    stdout, line = _one_error_line(capsys, "info")
    assert "interrupted yes: KeyboardInterrupt" in stdout and "steps    1" in stdout
    assert "interrupted before its end" in line and "cut off" not in line
    assert main(["verify", str(path), "--no-perception"]) == 2
    stdout, line = _one_error_line(capsys, "verify")
    assert "step 0: identical" in stdout and "interrupted" in line


@pytest.fixture()
def cut_episode(search_episode, tmp_path) -> Path:
    """The 3-step recording cut inside its last step: steps 0 and 1 complete."""
    data = search_episode.read_bytes()
    ends = step_end_offsets(search_episode)
    path = tmp_path / "src" / search_episode.name
    path.parent.mkdir()
    path.write_bytes(data[:(ends[-3] + ends[-2]) // 2])
    return path


def test_branch_on_a_cut_recording_reports_no_effect_and_exits_2(cut_episode, tmp_path, capsys):
    out = tmp_path / "branches"
    assert main(["branch", str(cut_episode), "--at", "1", "--method", "max-utility",
                 "--out", str(out)]) == 2
    stdout, line = _one_error_line(capsys, "branch")
    assert "no effect computed" in line and "cut off" in line
    table = pd.read_parquet(out / "branches.parquet")
    assert len(table) == 1 and not table["source_complete"].iloc[0]
    assert np.isnan(table["effect"].iloc[0]) and np.isnan(table["recorded_reward_after"].iloc[0])
    assert np.isfinite(table["branch_reward"].iloc[0])  # the branch itself ran


def test_compare_leaves_a_damaged_recordings_timings_out_and_says_so(search_episode, cut_episode,
                                                                     tmp_path, capsys):
    from objcomp_replay.replay.index import recording_row

    folder = cut_episode.parent
    whole = folder / "whole.mcap"
    whole.write_bytes(search_episode.read_bytes())
    rows = [recording_row(whole), {**recording_row(whole), "episode": cut_episode.stem,
                                   "mcap": cut_episode.name}]  # a row that claims it is whole
    pd.DataFrame(rows).to_parquet(folder / "episodes.parquet")
    assert main(["compare", str(folder)]) == 2
    stdout, line = _one_error_line(capsys, "compare")
    assert "mean seconds per step and stage" in stdout  # the whole recording's timings
    assert "left out of the timings" in line and "cut off" in line
    from analyzers.loading import load_step_timings

    skipped: list[str] = []
    with pytest.warns(UserWarning, match="left out of the timings"):
        timings = load_step_timings(folder, pd.DataFrame(rows).assign(run="."), skipped)
    assert set(timings["episode"]) == {"whole"} and len(skipped) == 1
