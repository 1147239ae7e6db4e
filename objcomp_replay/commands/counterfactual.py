"""`objcomp-replay counterfactual EPISODE --methods m1,m2 --out TABLE`: what each method would do."""

from __future__ import annotations

import argparse
from pathlib import Path

from objcomp_replay import options as opt
from objcomp_replay.execution.options import WORKERS_HELP, add_backend_options


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("counterfactual", help="decisions every method would make on a recording",
                       description="For every recorded step and every method: the action the "
                       "method would take on the recorded belief (or a re-sampled one), its value "
                       "and the values of all candidates, whether it would stop, and whether it "
                       "agrees with the executed action. A folder processes every .mcap in it.")
    p.add_argument("episode", type=Path, metavar="EPISODE", help="recording (.mcap) or folder")
    p.add_argument("--methods", default="all", type=opt.methods_list, metavar="M1,M2",
                   help="comma-separated methods (objcomp_replay.methods: the paper's four and "
                        "any installed plugin's), or 'all'")
    p.add_argument("--out", type=opt.out_file(".parquet", ".csv"), metavar="TABLE",
                   help="output table, .parquet or .csv (needed unless --step is given)")
    p.add_argument("--step", type=opt.index, default=None, metavar="K",
                   help="only step K of one recording, printed as text: each method's action, "
                   "value and top candidates (with --out, also its rows)")
    p.add_argument("--top", type=opt.count, default=3,
                   help="with --step: candidates shown per method, best first")
    p.add_argument("--rrd", type=opt.out_file(".rrd"), metavar="OUT.rrd",
                   help="also write the choices for the Rerun viewer (single recording only)")
    p.add_argument("--resample-belief", action="store_true",
                   help="re-sample the belief with the recorded seed and the MCMC settings below "
                   "instead of deciding on the recorded belief")
    p.add_argument("--pair-model", type=opt.pair_model, default=None, metavar="PATH",
                   help="with --resample-belief: perceive every recorded frame again with this "
                   "pair model (train-pair-model output) and re-sample the belief from its "
                   "pair probabilities")
    g = p.add_argument_group("MCMC settings for --resample-belief (default: as recorded)")
    g.add_argument("--n-samples", type=opt.count, help="|H|, samples kept after pruning")
    g.add_argument("--n-ess", type=opt.count, help="N_ESS, target minimum effective sample size")
    g.add_argument("--n-start", type=opt.count, help="N_start, CFTP start states")
    g.add_argument("--t-max", type=opt.count, help="T_max, horizon limit")
    p.add_argument("--workers", type=opt.count, default=None, help=f"for a folder: {WORKERS_HELP}")
    add_backend_options(p, what="a folder's replays")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from objcomp_replay.errors import InputError, RecordingError
    from objcomp_replay.execution import backend_from_args
    from objcomp_replay.printed_commands import rerun_command
    from objcomp_replay.replay.counterfactual import (check_table_path, counterfactual_episode,
                                                      mcmc_overrides, write_table)
    from objcomp_replay.replay.parallel import counterfactual_many, episode_paths, print_progress

    methods = args.methods
    if args.out is None and args.step is None:
        raise InputError("give --out TABLE for the table of every step, or --step K for one "
                         "step as text")
    if args.out is not None:
        check_table_path(args.out)
    overrides = mcmc_overrides(n_samples=args.n_samples, n_ess=args.n_ess,
                               n_start=args.n_start, t_max=args.t_max)
    if overrides and not args.resample_belief:
        raise InputError("MCMC settings need --resample-belief")
    if args.pair_model is not None and not args.resample_belief:
        raise InputError("--pair-model re-perceives the frame for a re-sampled belief: it needs "
                         "--resample-belief")
    resample = overrides if args.resample_belief else None
    paths = episode_paths(args.episode)
    single = len(paths) == 1 and not args.episode.is_dir()
    if args.step is not None:
        if not single or args.rrd:
            raise InputError("--step takes a single recording and no --rrd")
        return _one_step(paths[0], args.step, methods, resample, args)
    if args.rrd and not single:
        raise InputError("--rrd takes a single recording, not a folder")
    errors: list[str] = []
    if single:
        writer = None
        if args.rrd:
            from objcomp_replay.replay.counterfactual_rrd import CounterfactualRrdWriter

            writer = CounterfactualRrdWriter(args.rrd, paths[0], methods)

        def on_step(record, rows) -> None:
            if writer is not None:
                writer.log_step(record, rows)
            print(f"counterfactual {paths[0].name}: step {record.step} decided by "
                  f"{len(rows)} method(s)", flush=True)

        try:
            result = counterfactual_episode(paths[0], methods, resample=resample,
                                            on_step=on_step, pair_model=args.pair_model)
        finally:
            if writer is not None:
                writer.close()
        table = result.table
        if result.read_error is not None:
            errors.append(str(result.read_error))
    else:
        with backend_from_args(args) as backend:
            table, results = counterfactual_many(paths, methods, resample=resample,
                                                 backend=backend, pair_model=args.pair_model,
                                                 progress=print_progress("counterfactual"))
        for path, res, err in results:
            if res is None:
                errors.append(f"{path.name}: {err}")
            elif res.read_error is not None:
                errors.append(str(res.read_error))
    if not table.empty:
        write_table(table, args.out)
        _print_overview(table)
        print(f"table: {args.out} ({len(table)} rows)" + (f"; viewer: {rerun_command(args.rrd)}"
                                                        if args.rrd else ""))
    if errors:
        raise RecordingError(errors[0] if len(errors) == 1 else
                             f"{len(errors)} recording(s) damaged or unreadable; first: "
                             f"{errors[0]}")
    return 0


def _one_step(path: Path, step: int, methods: list[str], resample, args: argparse.Namespace
              ) -> int:
    """``--step K``: the text view of one step (objcomp_replay.replay.step_view)."""
    import pandas as pd

    from objcomp_replay.replay.counterfactual import TABLE_COLUMNS, step_rows, write_table
    from objcomp_replay.replay.step_view import read_step, step_text

    record, config = read_step(path, step)
    rows = step_rows(record, config, methods, episode=path.stem, resample=resample,
                     pair_model=args.pair_model)
    for line in step_text(record, rows, top=args.top, episode=path.name):
        print(line)
    if args.out is not None:
        table = pd.DataFrame(rows, columns=list(TABLE_COLUMNS))
        write_table(table, args.out)
        print(f"table: {args.out} ({len(table)} rows)")
    return 0


def _print_overview(table) -> None:
    from analyzers.decisions import agreement_with_executed, finished_early

    agree = agreement_with_executed(table).set_index("method")
    early = finished_early(table).set_index("method")
    for method in agree.index:
        row = agree.loc[method]
        parts = []
        if row["steps"]:
            parts.append(f"agrees with the executed action at {row['agrees']}/{row['steps']} "
                         "steps")
        if row["own_steps"]:
            parts.append(f"{'reproduces' if row['own_agree'] else 'DOES NOT reproduce'} its own "
                         f"{row['own_steps']} executed step(s)")
        parts.append(f"would have stopped early at {early.loc[method, 'early_steps']}")
        print(f"{method:>20}: " + "; ".join(parts))
