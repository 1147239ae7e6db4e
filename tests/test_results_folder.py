"""Committable results: `reproduce --results` writes ``<experiment>-seed<S>/`` (episodes.csv,
report.txt, results.json), `compare FOLDER` recomputes every verdict from it, and a page's
marked numbers are checked against that recomputation.

Made on a small real run (two scenes of the model protocol, two moves), never hand-written.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest

from objcomp_replay.cli import main
from objcomp_replay.provenance import ROW_COLUMNS
from objcomp_replay.reproduce.doc_numbers import check_document, parse_number
from objcomp_replay.reproduce.results_folder import (RESULTS_FILES, folder_name,
                                                     is_results_folder, recompute)

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.timeout(1800)


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("results_run")
    assert main(["reproduce", "--experiment", "search-model", "--scenes", "2", "--max-steps", "2",
                 "--out", str(root / "out"), "--results", str(root / "results"),
                 "--quiet"]) == 0
    return {"root": root, "folder": root / "results" / "search-model-cap2-seed0"}


def test_folder_names_say_experiment_cap_and_seed():
    assert folder_name("search-physics", 0) == "search-physics-seed0"
    assert folder_name("search-physics", 8191, 8) == "search-physics-seed8191"
    assert folder_name("search-model", 0, 12) == "search-model-cap12-seed0"
    assert folder_name("clearing", 3, 6) == "clearing-seed3"


def test_the_folder_holds_exactly_the_three_files_with_their_provenance(run):
    folder = run["folder"]
    assert sorted(p.name for p in folder.iterdir()) == sorted(RESULTS_FILES)
    assert sum(p.stat().st_size for p in folder.iterdir()) < 300_000
    for name in RESULTS_FILES:  # the run folder's own files, copied unchanged
        assert (folder / name).read_bytes() == (run["root"] / "out" / name).read_bytes()
    results = json.loads((folder / "results.json").read_text())
    table = pd.read_csv(folder / "episodes.csv")
    assert results["seed"] == 0 and results["experiment"] == "search-model"
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
    if head:
        assert results["provenance"]["git_commit"] == head
        assert set(table["git_commit"]) == {head}
    assert set(ROW_COLUMNS) <= set(table.columns)
    assert "== provenance" in (folder / "report.txt").read_text()
    # the run folder itself (recordings and their table) stays one `compare` reads whole
    assert is_results_folder(folder) and not is_results_folder(run["root"] / "out")


def test_compare_recomputes_every_verdict_from_the_folder(run, capsys):
    assert main(["compare", str(run["folder"])]) == 0
    out = capsys.readouterr().out
    assert "registered hypotheses, recomputed" in out
    assert out.strip().splitlines()[-1].endswith("verdicts equal results.json")
    rec = recompute(run["folder"])
    assert rec.ok and rec.compared > 100
    assert list(rec.verdicts["hypothesis"]) == ["H1", "H2", "H3", "H4", "H5", "H6"]


def test_compare_names_a_number_the_table_no_longer_gives(run, tmp_path, capsys):
    changed = tmp_path / "changed"
    shutil.copytree(run["folder"], changed)
    table = pd.read_csv(changed / "episodes.csv")
    first = table.index[table["method"] == "pomdp"][0]
    table.loc[first, "reward"] += 1.0
    table.to_csv(changed / "episodes.csv", index=False)
    assert main(["compare", str(changed)]) == 1
    out = capsys.readouterr().out
    assert "DIFFERS: verdicts H1 mean_diff: stored" in out
    assert "DIFFERS: summary pomdp reward_mean: stored" in out


def test_an_existing_results_folder_is_refused_before_any_work(run, capsys):
    capsys.readouterr()
    code = main(["reproduce", "--experiment", "search-model", "--scenes", "2", "--max-steps", "2",
                 "--out", str(run["root"] / "again"), "--results", str(run["root"] / "results"),
                 "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "already holds results" in err[0], err
    assert not (run["root"] / "again").exists()


def _num(v: float, fmt: str) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def _page(folder: str, results: dict, *, change: tuple[str, str] | None = None) -> str:
    """A page section with the run's numbers as a writer copies them from results.json."""
    lines = [f"<!-- results: {folder} -->", "",
             "| hypothesis | scenes | mean paired difference [95 % BCa] | d_z | power | "
             "Wilcoxon p (Holm) | verdict |", "|---|---|---|---|---|---|---|"]
    for v in results["verdicts"]:
        lines.append(f"| {v['hypothesis']} {v['finding']} | {v['scenes']} | "
                     f"{_num(v['mean_diff'], '+.2f')} [{_num(v['ci_low'], '.2f')}, "
                     f"{_num(v['ci_high'], '.2f')}] | {_num(v['d_z'], '.2f')} | "
                     f"{_num(v['power'], '.2f')} | {_num(v['p_holm'], '.2g')} | "
                     f"**{v['verdict']}** |")
    counts = {c["method"]: c for c in results["counts"]}
    lines += ["", "Some words between the tables.", "", f"<!-- results: {folder} -->",
              "| method | episodes | mean reward (95 % CI) | sd | moves | successes / failures |",
              "|---|---|---|---|---|---|"]
    for s in results["summary"]:
        c = counts[s["method"]]
        lines.append(f"| {s['method']} | {s['episodes']} | {s['reward_mean']:.2f} "
                     f"[{s['reward_ci_low']:.2f}, {s['reward_ci_high']:.2f}] | "
                     f"{s['reward_std']:.2f} | {s['moves_mean']:.2f} | "
                     f"{c['successes_total']} / {c['failures_total']} |")
    text = "\n".join(lines) + "\n"
    if change is not None:
        assert change[0] in text
        text = text.replace(change[0], change[1], 1)
    return text


def test_a_page_copying_the_folder_passes_and_one_changed_number_fails(run, tmp_path):
    results = json.loads((run["folder"] / "results.json").read_text())
    rel = run["folder"].relative_to(run["root"])
    page = tmp_path / "page.md"
    page.write_text(_page(str(rel), results))
    report = check_document(page, run["root"])
    assert len(report.tables) == 2 and not report.problems, report.problems
    assert report.checked == 6 * 8 + 4 * 8
    first = results["summary"][0]
    shown = f"| {first['method']} | {first['episodes']} | {first['reward_mean']:.2f} "
    page.write_text(_page(str(rel), results, change=(shown, shown.replace(
        f"{first['reward_mean']:.2f}", f"{first['reward_mean'] + 0.01:.2f}"))))
    problems = check_document(page, run["root"]).problems
    assert len(problems) == 1 and f"{first['method']} mean reward (95 % CI): page says" in problems[0]


def test_a_marked_table_must_be_recomputable_and_its_folder_must_exist(run, tmp_path):
    page = tmp_path / "page.md"
    page.write_text("<!-- results: nowhere/search-model-seed0 -->\n| method | episodes |\n|---|---|\n"
                    "| pomdp | 2 |\n")
    (problem,) = check_document(page, run["root"]).problems
    assert "not a results folder" in problem
    rel = run["folder"].relative_to(run["root"])
    page.write_text(f"<!-- results: {rel} -->\n| method | wins |\n|---|---|\n| pomdp | 2 |\n")
    (problem,) = check_document(page, run["root"]).problems
    assert "no recomputation for column(s) ['wins']" in problem
    page.write_text("| method | episodes |\n|---|---|\n| pomdp | 99 |\n")  # unmarked
    assert check_document(page, run["root"]).tables == []


def test_printed_precision_decides_what_a_number_claims():
    assert parse_number("+0.59") == ("=", 0.59, pytest.approx(0.005))
    assert parse_number("5.2e-08")[1:] == (5.2e-08, pytest.approx(0.05e-08))
    assert parse_number("**−0.11**")[1] == -0.11
    assert parse_number("> 0.99")[:2] == (">", 0.99)
    assert parse_number("–") is None
    with pytest.raises(ValueError):
        parse_number("about 3")
    from objcomp_replay.reproduce.doc_numbers import _matches

    assert _matches(parse_number("+0.59"), 0.5949) and not _matches(parse_number("+0.59"), 0.5951)
    assert _matches(parse_number("5.2e-08"), 5.24e-08) and not _matches(parse_number("5.2e-08"), 5.26e-08)
    assert _matches(parse_number("> 0.99"), 0.995) and not _matches(parse_number("> 0.99"), 0.99)
    assert _matches(parse_number("120"), 120) and not _matches(parse_number("120"), 121)


@pytest.fixture(scope="module")
def second(run) -> Path:
    """A second real run (the same initial recordings, the registered second seed)."""
    from objcomp_replay.reproduce.registration import REPLICATION_SEED

    assert main(["reproduce", "--experiment", "search-model", "--scenes", "2", "--recordings",
                 str(run["root"] / "out" / "initial"), "--seed", str(REPLICATION_SEED),
                 "--max-steps", "2", "--out", str(run["root"] / "out2"), "--results",
                 str(run["root"] / "results"), "--quiet"]) == 0
    return run["root"] / "results" / f"search-model-cap2-seed{REPLICATION_SEED}"


@pytest.mark.slow
def test_two_seeds_side_by_side_with_the_registered_replication_rule(run, second, capsys):
    """The second seed's folder beside the first: each folder recomputed, then each finding's
    two verdicts and its replication label."""
    from objcomp_replay.reproduce.registration import REPLICATION_SEED, replication

    capsys.readouterr()
    assert main(["compare", str(run["folder"]), str(second)]) == 0
    out = capsys.readouterr().out
    table = out[out.index("== replication"):].splitlines()
    first = {v["hypothesis"]: v["verdict"]
             for v in json.loads((run["folder"] / "results.json").read_text())["verdicts"]}
    other = {v["hypothesis"]: v["verdict"]
             for v in json.loads((second / "results.json").read_text())["verdicts"]}
    assert "seed 0" in table[1] and f"seed {REPLICATION_SEED}" in table[1]
    for key in first:
        (line,) = [t for t in table if t.strip().startswith(f"{key} ")]
        label = replication({0: first[key], REPLICATION_SEED: other[key]})
        assert line.rstrip().endswith(label) and first[key] in line and other[key] in line
    assert out.count("verdicts equal results.json") == 2


def test_several_folders_must_all_be_results_folders(run, capsys):
    capsys.readouterr()
    assert main(["compare", str(run["folder"]), str(run["root"] / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "only when each is a results folder" in err[0]


@pytest.mark.slow
def test_rendered_tables_are_what_the_page_check_accepts(run, second, tmp_path, capsys,
                                                         monkeypatch):
    """compare --markdown prints the tables a page holds: every number of the two folders'
    method and hypothesis tables and the findings side by side is checked and equal; a changed
    verdict of one seed is named."""
    monkeypatch.chdir(run["root"])
    names = [run["folder"].relative_to(run["root"]), second.relative_to(run["root"])]
    capsys.readouterr()
    assert main(["compare", "--markdown", *map(str, names)]) == 0
    text = capsys.readouterr().out
    tables = [line for line in text.splitlines() if line.startswith("<!-- results:")]
    assert len(tables) == 5  # two method tables, two hypothesis tables, one of findings
    page = tmp_path / "page.md"
    page.write_text(text)
    report = check_document(page, run["root"])
    assert len(report.tables) == 5 and not report.problems, report.problems
    results = json.loads((run["folder"] / "results.json").read_text())
    n_hyp = sum(1 for v in results["verdicts"] if v["scenes"])
    assert report.checked > 2 * (6 * len(results["summary"]) + 7 * n_hyp)
    finding = text[text.rindex("<!-- results:"):].splitlines()
    assert finding[1].startswith("| finding | seed 0 | seed 8191 | replication |")
    first_row = finding[3]
    verdict = first_row.split("|")[2].strip()
    other = "**unresolved**" if verdict != "**unresolved**" else "**reproduced**"
    page.write_text(text.replace(first_row, first_row.replace(verdict, other, 1)))
    (problem,) = check_document(page, run["root"]).problems
    assert "seed 0: page says" in problem


def test_markdown_refuses_a_folder_of_recordings(run, capsys):
    assert main(["compare", "--markdown", str(run["root"] / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--markdown renders results folders" in err[0]


def test_a_run_without_registered_hypotheses_renders_its_contrasts_and_the_page_reads_them(
        run, tmp_path):
    """A run whose methods no registered hypothesis names (as a peer's comparison, which needs
    its plugin: here the fixture's run with its hypotheses taken away) prints every paired
    contrast instead; the page check reads a contrast table; a changed number is named."""
    from dataclasses import replace

    from objcomp_replay.reproduce.doc_numbers import render_folder

    rec = recompute(run["folder"])
    name = str(run["folder"].relative_to(run["root"]))
    lines = render_folder(replace(rec, verdicts=rec.verdicts.iloc[0:0]), name)
    assert not any(line.startswith("| hypothesis |") for line in lines)
    (row,) = [line for line in lines if line.startswith("| POMDP > Maximum utility |")]
    (header,) = [i for i, line in enumerate(lines) if line.startswith("| contrast | scenes |")]
    assert header < lines.index(row)
    assert sum(line.startswith("| ") and " > " in line for line in lines) == len(rec.contrasts)
    page = tmp_path / "page.md"
    text = "\n".join(lines) + "\n"
    page.write_text(text)
    report = check_document(page, run["root"])
    assert len(report.tables) == 2 and not report.problems, report.problems
    cells = [c.strip() for c in row.strip("|").split("|")]
    page.write_text(text.replace(row, row.replace(cells[2], "+9.99 [9.98, 9.99]", 1)))
    problems = check_document(page, run["root"]).problems
    assert problems and all("POMDP > Maximum utility mean paired difference [95 % BCa]: page "
                            "says" in p for p in problems), problems
