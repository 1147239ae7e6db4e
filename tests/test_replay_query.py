"""The query API: a folder of recordings as documented tables, equal to what the reader says,
the same with one or two worker processes, and a cut recording giving its complete steps."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from objcomp_replay.replay.query import COLUMNS, Recordings
from objcomp_replay.replay.reader import EpisodeReader

SAMPLES = Path(__file__).resolve().parents[1] / "datasets" / "episodes"
DOC = Path(__file__).resolve().parents[1] / "docs" / "query.md"


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    sample = min(SAMPLES.glob("*.mcap"))
    root = tmp_path_factory.mktemp("query")
    shutil.copy(sample, root / sample.name)
    data = sample.read_bytes()
    sub = root / "damaged"
    sub.mkdir()
    (sub / "cut.mcap").write_bytes(data[: int(len(data) * 0.8)])
    return root


def test_tables_have_the_documented_columns(folder: Path) -> None:
    recs = Recordings(folder)
    doc = DOC.read_text()
    for name, columns in COLUMNS.items():
        table = recs.table(name)
        assert tuple(table.columns) == columns, name
        assert not table.empty, name
        for column in columns:
            assert f"`{column}`" in doc, f"{name}.{column} is not documented in docs/query.md"


def test_tables_agree_with_the_reader(folder: Path) -> None:
    recs = Recordings(folder)
    sample = min(folder.glob("*.mcap"))
    reader = EpisodeReader(sample)
    records = list(reader.steps())
    steps = recs.steps[recs.steps["episode"] == sample.stem]
    assert list(steps["action"]) == [r.decision.action.label for r in records]
    assert np.allclose(steps["entropy"], [r.belief.entropy() for r in records])
    assert steps["cumulative_reward"].iloc[-1] == pytest.approx(
        sum(r.outcome.reward for r in records if r.outcome is not None))
    cands = recs.candidates[recs.candidates["episode"] == sample.stem]
    chosen = cands[cands["chosen"]]
    assert list(chosen["action"]) == list(steps["action"])  # one chosen candidate per step
    assert list(chosen["value"]) == list(steps["value"])
    beliefs = recs.beliefs[recs.beliefs["episode"] == sample.stem]
    assert np.allclose(beliefs.groupby("step")["weight"].sum(), 1.0)
    assert (beliefs[beliefs["rank"] == 1].set_index("step")["weight"]
            == steps.set_index("step")["top_prob"]).all()
    timings = recs.timings[recs.timings["episode"] == sample.stem]
    assert len(timings) == sum(len(r.timings) for r in records)
    ep = recs.episodes.set_index("episode").loc[sample.stem]
    assert ep["method"] == reader.config.method and ep["n_steps"] == len(records)


def test_a_cut_recording_gives_its_complete_steps_and_is_named(folder: Path) -> None:
    recs = Recordings(folder)
    cut = recs.episodes.set_index("episode").loc["cut"]
    assert bool(cut["truncated"])
    n = int(cut["n_steps"])
    assert (recs.steps["episode"] == "cut").sum() == n
    assert any(p.startswith("cut.mcap") for p in recs.problems)


@pytest.mark.slow
def test_two_workers_give_the_same_tables(folder: Path) -> None:
    one, two = Recordings(folder, workers=1), Recordings(folder, workers=2)
    for name in COLUMNS:
        a, b = one.table(name), two.table(name)
        if name == "episodes":
            a, b = a.drop(columns="path"), b.drop(columns="path")
        pd.testing.assert_frame_equal(a, b)
