"""`compare DIR` end to end on a synthetic results folder (no recordings: --no-timings)."""

from __future__ import annotations

import pandas as pd
import pytest
from matplotlib.image import imread

from analyzers.compare import build_report, compare_directory
from objcomp_replay.cli import main
from tests.test_analyzers_stats import cf_table, episodes_table


def write_folder(root):
    table = episodes_table()
    for task in ("clearing", "search"):
        sub = root / task
        sub.mkdir(parents=True)
        table[table.task == task].to_parquet(sub / "episodes.parquet")
    cf_table().to_csv(root / "clearing" / "my_counterfactuals.csv", index=False)
    pd.DataFrame({"unrelated": [1]}).to_parquet(root / "other.parquet")
    return table


@pytest.mark.slow
def test_compare_directory_finds_tables_by_content(tmp_path):
    table = write_folder(tmp_path)
    rep = compare_directory(tmp_path, timings=False)
    assert len(rep.episodes) == len(table)
    assert set(rep.episodes.run) == {"clearing", "search"}
    assert len(rep.counterfactual) == len(cf_table())
    assert rep.early.set_index("method").loc["best-segmentation", "early_episodes"] == 1
    assert rep.mean_timings is None


@pytest.mark.slow
def test_compare_cli_prints_tables_and_writes_plot(tmp_path, capsys):
    write_folder(tmp_path)
    fig = tmp_path / "fig" / "compare.png"
    assert main(["compare", str(tmp_path), "--no-timings", "--plot", str(fig)]) == 0
    out = capsys.readouterr().out
    for heading in ("reward per method", "Kruskal-Wallis", "Conover", "Mann-Whitney",
                    "decision agreement", "finished early"):
        assert heading in out
    img = imread(fig)
    assert img.shape[0] > 100 and img.shape[1] > 300 and img[..., :3].std() > 0.05


def test_compare_cli_missing_folder_is_one_line(tmp_path, capsys):
    assert main(["compare", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such directory" in err[0]
    (tmp_path / "file").write_text("x")
    assert main(["compare", str(tmp_path / "file")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is a file" in err[0] and "no such directory" not in err[0]
    (tmp_path / "empty").mkdir()
    assert main(["compare", str(tmp_path / "empty")]) == 2
    assert "no episodes.parquet" in capsys.readouterr().err


@pytest.mark.slow
def test_report_with_timings_builds_three_panel_figure():
    long = pd.DataFrame([{"episode": "e", "method": "pomdp", "step": s, "stage": st,
                          "seconds": 0.1 * (s + 1)} for s in range(3)
                         for st in ("perceive", "belief", "decide")])
    rep = build_report(episodes_table(), cf_table(), long)
    fig = rep.figure()
    # rewards, one running-time panel per method (one here), agreement (+ its colour bar)
    assert len([ax for ax in fig.axes if ax.get_label() != "<colorbar>"]) == 3
    assert rep.mean_timings.shape == (3, 3)


def test_compare_on_sample_episode_reads_step_timings(tmp_path, capsys):
    from pathlib import Path

    samples = Path(__file__).resolve().parents[1] / "datasets" / "episodes"
    fig = tmp_path / "sample.png"
    assert main(["compare", str(samples), "--plot", str(fig)]) == 0
    out = capsys.readouterr().out
    assert "mean seconds per step and stage" in out and "decision agreement" in out
    assert fig.stat().st_size > 10_000


@pytest.mark.slow
def test_compare_prints_the_model_protocols_counts_per_method(tmp_path, capsys):
    """Model-protocol rows carry reveals, revealed grasps and filter misses: compare totals them
    per task and method (paper order); physics rows have none, and no such table is printed."""
    from analyzers.compare import format_report, protocol_counts

    table = episodes_table()
    assert protocol_counts(table).empty
    k = len(table)
    model = table.assign(reveals=[i % 2 for i in range(k)], revealed_grasps=[i % 3 == 0 for i in range(k)],
                         filter_misses=list(range(k)))
    counts = protocol_counts(model)
    for (task, method), sub in model.groupby(["task", "method"]):
        row = counts[(counts.task == task) & (counts.method == method)].iloc[0]
        assert row.filter_misses == sub.filter_misses.sum() and row.episodes == len(sub)
        assert row.reveals == sub.reveals.sum() and row.revealed_grasps == sub.revealed_grasps.sum()
    first = counts[counts.task == counts.task.iloc[0]].method.tolist()
    assert first.index("best-segmentation") < first.index("max-utility")
    text = format_report(build_report(model, pd.DataFrame()))
    assert "== model protocol per method" in text and "filter_misses" in text
    assert "model protocol" not in format_report(build_report(table, pd.DataFrame()))
