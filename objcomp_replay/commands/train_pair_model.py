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
    p.add_argument("--textured-suites", default="",
                   help="comma-separated suites whose household objects get printed textures "
                        "(meant for the training-only suite training-v1)")
    p.add_argument("--suite-weights", default="",
                   help="comma-separated relative total weight of each suite's pairs in training "
                        "and calibration, e.g. 1,1,0.35 (default: every pair weighs 1)")
    p.add_argument("--max-depth", type=int, default=3,
                   help="depth of each boosted tree")
    p.add_argument("--n-estimators", type=int, default=200,
                   help="boosted trees per seed")
    p.add_argument("--no-noise", action="store_true", help="noise-free frames only")
    p.add_argument("--extra-view", action="store_true",
                   help="also render each scene from a second camera view (azimuth 135, elevation 60)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=run)


def settings_textured(args: argparse.Namespace) -> tuple[str, ...]:
    """The --textured-suites list (empty: no suite is painted)."""
    return tuple(s for s in args.textured_suites.split(",") if s)


def run(args: argparse.Namespace) -> int:
    from objcomp_replay.perception.config import PerceptionConfig
    from objcomp_replay.perception.training import (TrainingSettings, collect_sim_pairs,
                                                   fit_pair_model, load_training_suite,
                                                   save_pair_model)

    from objcomp_replay.sim.scene_spec import is_evaluation_suite

    suites = tuple(s for s in args.suites.split(",") if s)
    held_out = [s for s in suites if is_evaluation_suite(s)]
    if held_out:
        raise InputError(f"--suites names the evaluation suite(s) {', '.join(held_out)}: "
                         f"evaluation suites are never trained on")
    if args.scenes < 2:
        raise InputError(f"--scenes must be at least 2, got {args.scenes}")
    for s in suites:
        n = len(load_training_suite(s))
        if args.scenes > n - 10:
            raise InputError(f"--scenes {args.scenes} overlaps the 10 held-out scenes of {s} "
                             f"({n} scenes): use at most {n - 10}")
    for s in settings_textured(args):
        if s not in suites:
            raise InputError(f"--textured-suites names {s!r}, which is not among --suites {args.suites}")
    try:
        weights = tuple(float(w) for w in args.suite_weights.split(",") if w)
    except ValueError:
        raise InputError(f"--suite-weights must be numbers, got {args.suite_weights!r}") from None
    if weights and (len(weights) != len(suites) or min(weights) <= 0):
        raise InputError(f"--suite-weights needs one positive weight per suite ({len(suites)}), "
                         f"got {args.suite_weights!r}")
    if args.max_depth < 1 or args.n_estimators < 1:
        raise InputError(f"--max-depth and --n-estimators must be at least 1, "
                         f"got {args.max_depth} and {args.n_estimators}")
    if args.out.suffix != ".json":
        raise InputError(f"--out must end in .json, got {args.out}")
    settings = TrainingSettings(suites=suites, scenes_per_suite=args.scenes,
                                noise_modes=(False,) if args.no_noise else (False, True),
                                views=TrainingSettings.views + (((135.0, 60.0),) if args.extra_view else ()),
                                seed=args.seed,
                                textured_suites=settings_textured(args),
                                suite_weights=weights, max_depth=args.max_depth,
                                n_estimators=args.n_estimators)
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
