"""`objcomp-replay index DIR`: rebuild DIR/episodes.parquet from the recordings in DIR alone."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("index", help="rebuild a folder's episodes table from its recordings",
                       description="Read every DIR/*.mcap and write DIR/episodes.parquet with one "
                       "row per readable recording; recordings that did not reach their end "
                       "(cut off, corrupt, interrupted) are flagged complete=False with their "
                       "problems, so compare leaves them out. Exit 2 when any recording is "
                       "incomplete or unreadable (after writing the table).")
    p.add_argument("dir", type=Path, metavar="DIR", help="folder of episode recordings")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from objcomp_replay.errors import RecordingError
    from objcomp_replay.replay.index import index_folder

    result = index_folder(args.dir)
    table = result.table
    incomplete = result.incomplete
    for row in incomplete.itertuples():
        print(f"incomplete  {row.mcap}: {row.problems}")
    for text in result.unreadable:
        print(f"unreadable  {text}")
    print(f"{len(table)} episode(s) indexed in {result.path} ({len(table) - len(incomplete)} "
          f"complete, {len(incomplete)} incomplete, {len(result.unreadable)} unreadable)")
    problems = [f"{r.mcap}: {r.problems}" for r in incomplete.itertuples()] + result.unreadable
    if problems:
        raise RecordingError(f"{len(problems)} recording(s) incomplete or unreadable (listed "
                             f"above, flagged in the table); first: {problems[0]}")
    return 0
