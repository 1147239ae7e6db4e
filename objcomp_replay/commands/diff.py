"""``objcomp-replay diff A B [--out T] [--rrd D.rrd]``: where two episodes part, and why.

A and B are two recordings of the same scene (or two folders, paired by scene and seed). Prints
the first divergence (step, stage, what differs) and per step the deltas of belief entropy,
top-composition probability, chosen action and value, and reward.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from objcomp_replay import options as opt

SHOWN = ["step", "stage", "a_action", "b_action", "a_value", "b_value", "entropy_delta",
         "top_prob_delta", "reward_delta"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("diff", help="first divergence between two episodes (or folders)",
                       description="Align two recorded episodes of the same scene by step and "
                       "find the first step where they differ: its stage (frame, percept, "
                       "belief, decision, outcome) and what differs; per step the deltas of "
                       "belief entropy, top-composition probability, chosen action and its "
                       "value, and reward. A branch and its parent are aligned at the branch "
                       "step. Two folders pair their recordings by scene and seed.")
    p.add_argument("a", type=Path, metavar="A", help="recording (.mcap) or folder")
    p.add_argument("b", type=Path, metavar="B", help="recording (.mcap) or folder")
    p.add_argument("--out", type=opt.out_file(".parquet", ".csv"), metavar="TABLE",
                   help="per-step table (.parquet or .csv); for folders also TABLE's stem"
                   "+'.pairs' with one row per pair")
    p.add_argument("--rrd", type=opt.out_file(".rrd"), metavar="D.rrd",
                   help="both episodes side by side on one step timeline, divergence marked "
                   "(two recordings only)")
    p.add_argument("--workers", type=opt.count, default=1, help="processes for folders")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from objcomp_replay.errors import InputError
    from objcomp_replay.replay.counterfactual import check_table_path, write_table

    for path in (args.a, args.b):
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such file or folder")
    if args.a.is_dir() != args.b.is_dir():
        raise InputError("diff takes two recordings or two folders, not one of each")
    if args.out is not None:
        check_table_path(args.out)
    if args.rrd is not None and args.rrd.suffix != ".rrd":
        raise InputError(f"--rrd must end in .rrd, got {args.rrd}")
    if args.a.is_dir():
        if args.rrd is not None:
            raise InputError("--rrd takes two recordings, not folders")
        return _folders(args, write_table)
    return _pair(args, write_table)


def _pair(args: argparse.Namespace, write_table) -> int:
    from objcomp_replay.printed_commands import rerun_command
    from objcomp_replay.replay.diff import diff_episodes

    writer = None
    if args.rrd is not None:
        from objcomp_replay.replay.diff_rrd import DiffRrdWriter

        writer = DiffRrdWriter(args.rrd, args.a, args.b)
    try:
        result = diff_episodes(args.a, args.b, on_step=writer.log_step if writer else None)
    finally:
        if writer is not None:
            writer.close(result.divergence if "result" in locals() else None)
    for note in result.notes:
        print(f"note: {note}")
    print(result.summary())
    if not result.table.empty:
        print(result.table[SHOWN].to_string(index=False, float_format=lambda v: f"{v:+.3f}",
                                            na_rep="-"))
    if args.out is not None:
        write_table(result.table, args.out)
        print(f"table: {args.out} ({len(result.table)} steps)")
    if writer is not None:
        print(f"viewer: {rerun_command(args.rrd)}")
    if result.damage:  # the complete steps were compared and printed; the damage is an error
        from objcomp_replay.errors import RecordingError

        raise RecordingError(f"{'; '.join(result.damage)}; compared the complete steps only")
    return 0


def _folders(args: argparse.Namespace, write_table) -> int:
    from objcomp_replay.replay.diff import diff_folders
    from objcomp_replay.replay.parallel import print_progress

    pairs, steps, notes = diff_folders(args.a, args.b, workers=args.workers,
                                       progress=print_progress("diff"))
    for note in notes:
        print(f"note: {note}")
    if not pairs.empty:
        diverged = pairs["divergence_step"].notna()
        print(pairs[["a", "b", "divergence_step", "stage", "headline"]].to_string(
            index=False, na_rep="-"))
        print(f"\n{int(diverged.sum())} of {len(pairs)} pair(s) diverge")
        if diverged.any():
            stages = pairs.loc[diverged, "stage"].value_counts()
            print("first differing stage: " + ", ".join(f"{s} {n}" for s, n in stages.items()))
    if args.out is not None:
        write_table(steps, args.out)
        pairs_path = args.out.with_name(f"{args.out.stem}.pairs{args.out.suffix}")
        write_table(pairs, pairs_path)
        print(f"tables: {args.out} ({len(steps)} steps), {pairs_path} ({len(pairs)} pairs)")
    return 0
