"""``objcomp-replay train-pair-model``: regenerate the shipped pair model from simulated scenes."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from objcomp_replay.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser("train-pair-model",
                              help="train the same-object pair model on simulated scenes")
    p.add_argument("--scenes", type=int, default=50,
                   help="first N scenes of each suite (the last 10 are kept for evaluation)")
    p.add_argument("--out", type=Path, default=Path("datasets/models/pair_model.json"))
    p.add_argument("--suites", default="clearing-v1,search-v1")
    p.add_argument("--no-noise", action="store_true", help="noise-free frames only")
    p.add_argument("--extra-view", action="store_true",
                   help="also render each scene from a second camera view (azimuth 135, elevation 60)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from objcomp_replay.perception.config import PerceptionConfig
    from objcomp_replay.perception.training import (TrainingSettings, collect_sim_pairs,
                                                   fit_pair_model, save_pair_model)
    from objcomp_replay.sim import load_suite

    suites = tuple(s for s in args.suites.split(",") if s)
    if args.scenes < 2:
        raise InputError(f"--scenes must be at least 2, got {args.scenes}")
    for s in suites:
        n = len(load_suite(s))
        if args.scenes > n - 10:
            raise InputError(f"--scenes {args.scenes} overlaps the 10 held-out scenes of {s} "
                             f"({n} scenes): use at most {n - 10}")
    if args.out.suffix != ".json":
        raise InputError(f"--out must end in .json, got {args.out}")
    settings = TrainingSettings(suites=suites, scenes_per_suite=args.scenes,
                                noise_modes=(False,) if args.no_noise else (False, True),
                                views=TrainingSettings.views + (((135.0, 60.0),) if args.extra_view else ()),
                                seed=args.seed)
    t0 = time.perf_counter()
    data = collect_sim_pairs(settings, PerceptionConfig(), progress=not args.quiet)
    model, metrics = fit_pair_model(data, settings)
    metrics["collect_s"] = data.info["collect_s"]
    metrics["total_s"] = time.perf_counter() - t0
    path, meta = save_pair_model(model, args.out, settings, metrics)
    cal = metrics["out_of_fold_calibrated"]
    print(f"wrote {path} and {meta}: {len(data.y)} pairs from {data.info['n_scenes']} scenes; "
          f"out-of-fold (by scene) AUC {cal['auc']:.3f}, Brier {cal['brier']:.3f}, "
          f"ECE {cal['ece']:.3f}")
    return 0
