"""branch: the recorded method from a recorded state reproduces the recorded continuation."""

from __future__ import annotations

import numpy as np
import pandas as pd

from objcomp_replay.cli import main
from objcomp_replay.sim.branch import branch_episode, branch_seed
from objcomp_replay.replay.reader import EpisodeReader


def test_branch_with_recorded_method_reproduces_continuation(search_episode, tmp_path):
    recorded = list(EpisodeReader(search_episode).steps())
    at = 1
    method = recorded[0].decision.method
    table = branch_episode(search_episode, at, method, tmp_path)
    assert len(table) == 1 and table["effect"].iloc[0] == 0.0
    branch = list(EpisodeReader(tmp_path / table["mcap"].iloc[0]).steps())
    assert [r.step for r in branch] == [r.step for r in recorded[at:]]
    for a, b in zip(recorded[at:], branch):
        assert np.array_equal(a.frame.rgb, b.frame.rgb)
        assert np.array_equal(a.frame.depth, b.frame.depth)
        assert np.array_equal(a.belief.weights, b.belief.weights)
        assert a.decision.action == b.decision.action
        assert a.decision.value == b.decision.value
        assert a.outcome.reward == b.outcome.reward
        assert a.outcome.lifted_bodies == b.outcome.lifted_bodies


def test_branch_cli_other_method_and_runs(search_episode, tmp_path, capsys):
    out = tmp_path / "branches"
    assert main(["branch", str(search_episode), "--at", "1", "--method", "best-segmentation",
                 "--runs", "2", "--out", str(out)]) == 0
    assert "effect" in capsys.readouterr().out
    table = pd.read_parquet(out / "branches.parquet")
    assert list(table["run"]) == [0, 1]
    assert set(table["method"]) == {"best-segmentation"}
    np.testing.assert_allclose(table["effect"],
                               table["branch_reward"] - table["recorded_reward_after"])
    cfg = EpisodeReader(search_episode).config
    assert EpisodeReader(out / table["mcap"].iloc[0]).config.seed == cfg.seed
    assert EpisodeReader(out / table["mcap"].iloc[1]).config.seed == branch_seed(cfg, 1, 1)
    # the branch folder is comparable like any results folder
    assert main(["compare", "--no-timings", str(out)]) == 0
    assert "counterfactual rollouts" in capsys.readouterr().out


def test_branch_bad_step_is_one_line(search_episode, tmp_path, capsys):
    assert main(["branch", str(search_episode), "--at", "99", "--method", "pomdp",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no step 99" in err[0]
