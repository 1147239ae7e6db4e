"""counterfactual: one row per step and method; the executed method reproduces every executed action."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from objcomp_replay.cli import main
from objcomp_replay.replay.counterfactual import TABLE_COLUMNS, counterfactual_episode
from objcomp_replay.replay.reader import EpisodeReader
from objcomp_replay.methods import names

METHODS = tuple(names())  # every registered method


@pytest.fixture(scope="module")
def search_table(search_episode):
    return counterfactual_episode(search_episode, list(METHODS)).table


def test_table_shape_and_columns(search_table, search_episode):
    n = EpisodeReader(search_episode).n_steps
    assert len(search_table) == n * len(METHODS)
    assert set(TABLE_COLUMNS) <= set(search_table.columns)
    assert not search_table.duplicated(["step", "method"]).any()
    for _, row in search_table.iterrows():
        assert len(json.loads(row["candidates"])) == len(json.loads(row["values"])) == \
            row["n_candidates"]
        assert row["stop"] == (row["action"] == "stop")


def assert_executed_rows_match(table, path):
    records = list(EpisodeReader(path).steps())
    method = records[0].decision.method
    own = table[table["method"] == method].set_index("step")
    assert len(own) == len(records)
    for rec in records:
        row = own.loc[rec.step]
        assert row["action"] == rec.decision.action.label
        assert row["value"] == rec.decision.value
        assert json.loads(row["values"]) == np.asarray(rec.decision.values).tolist()
        assert bool(row["agrees"]) and row["stop"] == rec.decision.stop


def test_executed_method_reproduces_executed_actions(search_table, search_episode):
    assert_executed_rows_match(search_table, search_episode)


def test_executed_planning_method_reproduces_executed_actions(clearing_episode):
    table = counterfactual_episode(clearing_episode, ["pomdp", "best-segmentation"]).table
    assert_executed_rows_match(table, clearing_episode)


def test_reusing_the_executed_decision_changes_no_row(clearing_episode):
    """reproduce takes the executed method's decisions from recordings it has just made: the
    table is the one deciding again gives (wall time aside), the executed row's time is the
    recorded decide stage's, and the other methods still decide."""
    methods = ["pomdp", "best-segmentation"]
    decided = counterfactual_episode(clearing_episode, methods).table
    reused = counterfactual_episode(clearing_episode, methods, reuse_executed=True).table
    cols = [c for c in decided.columns if c != "decide_s"]
    pd.testing.assert_frame_equal(decided[cols], reused[cols])
    assert_executed_rows_match(reused, clearing_episode)
    records = {r.step: r for r in EpisodeReader(clearing_episode).steps()}
    own = reused[reused["method"] == "pomdp"]
    assert [records[s].timings["decide"] for s in own["step"]] == own["decide_s"].tolist()
    # a re-sampled belief is another belief: its rows are decided, never taken from the recording
    resampled = counterfactual_episode(clearing_episode, ["pomdp"], resample={"n_samples": 50},
                                       reuse_executed=True).table
    assert (resampled["belief_source"] == "resampled").all()
    assert not set(resampled["decide_s"]) & {r.timings["decide"] for r in records.values()}


def test_counterfactual_is_deterministic(search_episode, search_table):
    methods = ["max-utility", "pomdp-hallucination"]  # a greedy and a sampling planner
    again = counterfactual_episode(search_episode, methods).table
    cols = [c for c in search_table.columns if c != "decide_s"]
    first = search_table[search_table["method"].isin(methods)].reset_index(drop=True)
    pd.testing.assert_frame_equal(first[cols], again[cols])


def test_agrees_means_same_grasp(search_table, search_episode):
    """``agrees`` checked against the recorded decision itself: the same kind and, for a grasp,
    the same patch set (read from the recorded belief, not from the table's keys) and destination."""
    records = {r.step: r for r in EpisodeReader(search_episode).steps()}
    seen = {True: 0, False: 0}
    for _, row in search_table.iterrows():
        rec = records[int(row["step"])]
        done = rec.decision.action
        if row["kind"] == "stop" or done.kind == "stop":
            same = row["kind"] == done.kind
        else:
            patches = tuple(int(p) for p in str(row["target_patches"]).split(","))
            if row["belief_source"] == "recorded":
                assert patches == tuple(rec.belief.hypotheses[int(row["target"])])
            same = (row["kind"] == done.kind and row["destination"] == done.destination
                    and set(patches) == set(rec.belief.hypotheses[done.target]))
        assert bool(row["agrees"]) == same, (row["step"], row["method"], row["action_key"])
        seen[same] += 1
    assert seen[True] and seen[False]  # both answers occur, so both were checked


def test_cli_writes_parquet_csv_and_rrd(search_episode, tmp_path, capsys):
    rr.set_strict_mode(True)
    try:
        out = tmp_path / "cf.parquet"
        rrd = tmp_path / "cf.rrd"
        assert main(["counterfactual", str(search_episode), "--methods",
                     "best-segmentation,max-utility", "--out", str(out), "--rrd", str(rrd)]) == 0
        table = pd.read_parquet(out)
        assert set(table["method"]) == {"best-segmentation", "max-utility"}
        assert "agrees with the executed action" in capsys.readouterr().out
        entities = {c.entity_path for c in RrdReader(rrd).stream()}
        assert {"/decisions", "/frame/rgb", "/value/max-utility",
                "/values/best-segmentation"} <= entities
        csv = tmp_path / "cf.csv"
        assert main(["counterfactual", str(search_episode), "--methods", "max-utility",
                     "--out", str(csv)]) == 0
        assert len(pd.read_csv(csv)) == EpisodeReader(search_episode).n_steps
    finally:
        rr.set_strict_mode(False)


def test_resampled_belief(search_episode):
    table = counterfactual_episode(search_episode, ["max-utility"],
                                   resample={"n_samples": 100, "n_ess": 20}).table
    assert set(table["belief_source"]) == {"resampled"}
    assert (table["n_compositions"] <= 100).all()


def test_cli_bad_options_are_one_line(search_episode, tmp_path, capsys):
    cases = [["--methods", "nope", "--out", str(tmp_path / "t.csv")],
             ["--methods", "pomdp", "--out", str(tmp_path / "t.txt")],
             ["--methods", "pomdp", "--out", str(tmp_path / "t.csv"), "--n-samples", "10"]]
    for extra in cases:
        assert main(["counterfactual", str(search_episode), *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("objcomp-replay counterfactual: error:")


def test_folder_gives_one_table_over_recordings(search_episode, clearing_episode, tmp_path,
                                                capsys):
    folder = tmp_path / "two"
    folder.mkdir()
    for p in (search_episode, clearing_episode):
        (folder / p.name).write_bytes(p.read_bytes())
    out = tmp_path / "all.parquet"
    assert main(["counterfactual", str(folder), "--methods", "max-utility,pomdp",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    table = pd.read_parquet(out)
    assert set(table["episode"]) == {search_episode.stem, clearing_episode.stem}
    own = table[table["method"] == table["executed_method"]]
    assert own["agrees"].all() and len(own) > 0


def test_resampling_with_recorded_settings_reproduces_the_recording(search_episode, search_table):
    """Same MCMC settings and the recorded belief seed: the re-sampled belief is the recorded one."""
    table = counterfactual_episode(search_episode, ["max-utility"], resample={}).table
    assert set(table["belief_source"]) == {"resampled"}
    recorded = search_table[search_table["method"] == "max-utility"].reset_index(drop=True)
    cols = ["step", "action", "value", "values", "n_compositions"]
    pd.testing.assert_frame_equal(table[cols], recorded[cols])
