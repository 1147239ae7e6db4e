"""Every number docs/reproduction.md declares to come from a committed results folder equals its
recomputation from that folder (``objcomp_replay.reproduce.doc_numbers``: a table preceded by a
``results:`` marker naming ``results/<experiment>-seed<S>``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from objcomp_replay.reproduce.doc_numbers import check_document, marked_tables

REPO = Path(__file__).resolve().parents[1]
DOC = REPO / "docs" / "reproduction.md"


@pytest.mark.slow
def test_reproduction_numbers_equal_their_recomputation():
    tables = marked_tables(DOC.read_text())
    if not tables:
        pytest.skip("docs/reproduction.md names no committed results folder yet (no results "
                    "marker before any table)")
    report = check_document(DOC, REPO)
    assert not report.problems, "\n".join(report.problems)
    assert report.checked > 0
    for table in tables:  # a marker names a committed folder of the repository
        assert table.folder.startswith("results/"), f"{DOC.name}:{table.line}: {table.folder}"
