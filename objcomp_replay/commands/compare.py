"""`objcomp-replay compare DIR`: rewards with CIs, the paired analysis where methods share scenes,
the paper's significance tests, timings, agreement.

Given a results folder (``reproduce --results``: ``episodes.csv`` + ``results.json``), it
recomputes the report's registered verdicts and every number behind them from the table and
the recorded seed, prints them, and exits 1 when any differs from ``results.json``."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from objcomp_replay import options as opt


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="compare methods over a folder of episodes",
                       description="Per task and method mean reward with 95% CI over scenes; "
                       "where every method ran on the same scenes, the paired analysis (Friedman, "
                       "one-sided Wilcoxon signed-rank tests with Holm, bootstrap intervals of the "
                       "paired differences, effect sizes, power); the paper's unpaired tests "
                       "(Kruskal-Wallis and Conover post-hoc, one-sided Mann-Whitney U); running "
                       "time per step and stage, and decision agreement from counterfactual "
                       "tables found under DIR. Repeated runs of a scene are averaged within the "
                       "scene before any test. A results folder (reproduce --results: "
                       "episodes.csv and results.json) is recomputed instead: every registered "
                       "verdict and its numbers from episodes.csv and the recorded seed, exit 1 "
                       "if any differs from results.json.")
    p.add_argument("dir", type=Path, nargs="+", metavar="DIR",
                   help="folder with episodes.parquet (any depth); or one or more results "
                        "folders (several: one experiment's seeds, with the registered "
                        "replication rule's verdict per finding)")
    p.add_argument("--plot", type=opt.out_file(".png", ".pdf", ".svg"), metavar="FIG.png",
                   help="write the comparison figure")
    p.add_argument("--no-timings", action="store_true",
                   help="do not read the MCAPs for per-step running times")
    p.add_argument("--workers", type=opt.count, default=1,
                   help="processes reading the recordings for timings")
    p.add_argument("--p-adjust", default="holm", type=opt.one_of(opt.P_ADJUST_METHODS),
                   help="multiple-test correction of the Conover tests (scikit-posthocs names)")
    p.add_argument("--markdown", action="store_true",
                   help="results folders: print their tables for a page instead, each preceded "
                        "by the results marker that makes tests/test_results_docs.py check its "
                        "numbers (folders named as given, relative to the repository root)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from analyzers.compare import compare_directory, format_report
    from analyzers.plots import save_figure
    from objcomp_replay.errors import RecordingError
    from objcomp_replay.reproduce import results_folder

    from objcomp_replay.errors import InputError

    if all(results_folder.is_results_folder(d) for d in args.dir):
        return _recompute(args)
    if args.markdown:
        raise InputError("--markdown renders results folders (episodes.csv and results.json), "
                         f"and {next(d for d in args.dir if not results_folder.is_results_folder(d))} "
                         "is none")
    if len(args.dir) > 1:
        raise InputError("several folders are compared only when each is a results folder "
                         "(episodes.csv and results.json, no recordings)")
    args.dir = args.dir[0]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        report = compare_directory(args.dir, timings=not args.no_timings, p_adjust=args.p_adjust,
                                   workers=args.workers)
    print(format_report(report))
    for w in caught:
        if issubclass(w.category, UserWarning) and str(w.message) not in report.skipped:
            print(f"objcomp-replay compare: warning: {w.message}")
    if args.plot:
        print(f"\nfigure: {save_figure(report.figure(), args.plot)}")
    for text in report.skipped:
        print(f"objcomp-replay compare: skipped: {text}")
    if report.skipped:
        raise RecordingError(f"{len(report.skipped)} recording(s) or row(s) left out of the "
                             f"comparison (listed above); first: {report.skipped[0]}")
    return 0


def _recompute(args: argparse.Namespace) -> int:
    """Results folders: the registered analysis again from each one's table, checked against
    its results.json; several seeds of one experiment side by side with the replication rule."""
    from objcomp_replay.reproduce.results_folder import recompute, replication_table

    recs = [recompute(d) for d in args.dir]
    if args.markdown:
        from objcomp_replay.reproduce.doc_numbers import render

        print(render(Path.cwd(), [d.as_posix() for d in args.dir], recs), end="")
        for rec in recs:
            if not rec.ok:
                print(f"objcomp-replay compare: {rec.verdict_line()}")
        return 0 if all(r.ok for r in recs) else 1
    for i, rec in enumerate(recs):
        if i:
            print()
        _print_recomputation(rec, args.p_adjust, args.plot if i == 0 else None)
    if len(recs) > 1:
        print("\n== replication (docs/reproduction.md: a finding is replicated only where both "
              "registered seeds give the same verdict)")
        print(replication_table(recs).to_string(index=False))
    return 0 if all(r.ok for r in recs) else 1


def _print_recomputation(rec, p_adjust: str, plot: Path | None) -> None:
    """One results folder's recomputation (``plot``: its comparison figure)."""
    import pandas as pd

    from analyzers.compare import build_report, format_report
    from analyzers.plots import save_figure
    from objcomp_replay.provenance import describe

    fmt = {"float_format": lambda v: f"{v:.4g}", "index": False}
    print(f"== results folder {rec.folder}: experiment {rec.experiment}, seed {rec.seed}, "
          f"{rec.table['scene'].nunique()} scenes, {len(rec.table)} episodes")
    for label, text in describe(rec.stored.get("provenance")):
        print(f"{label:<9}{text}")
    if not rec.verdicts.empty:
        print("\n== registered hypotheses, recomputed (verdict by the wording rule)")
        print(rec.verdicts.to_string(**fmt))
    if rec.interaction:
        print("\n== registered subgroup interaction, recomputed")
        print(pd.DataFrame([rec.interaction]).to_string(**fmt))
    report = build_report(rec.table, pd.DataFrame(), seed=rec.seed, p_adjust=p_adjust)
    print("\n" + format_report(report))
    print("\n== counts per method, recomputed")
    print(rec.counts.to_string(index=False))
    if plot:
        print(f"\nfigure: {save_figure(report.figure(), plot)}")
    print()
    for text in rec.mismatches:
        print(f"DIFFERS: {text}")
    print(rec.verdict_line())
