"""``objcomp-replay demo``: a first look at the simulated world, one panel PNG per scene."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    sp = subparsers.add_parser("demo", help="build a few scenes of each suite and write a panel PNG per scene",
                               description="Build the first scenes of every suite and write an "
                               "RGB | depth | ground-truth panel per scene into DIR.")
    sp.add_argument("--out", required=True, help="output folder (created)")
    sp.add_argument("--scenes", type=int, default=3, help="scenes per suite (default 3)")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--noise", action="store_true", help="apply the Kinect-style depth noise model")
    sp.set_defaults(func=run)


def write_scene_panels(out: Path, n_scenes: int, seed: int = 0, noise: bool = False) -> list[Path]:
    """Panels for the first ``n_scenes`` scenes of every suite; returns the paths written."""
    from objcomp_replay.errors import InputError
    from objcomp_replay.sim import CameraConfig, SimWorld, available_suites, load_suite
    from objcomp_replay.sim.panel import write_panel

    if n_scenes < 1:
        raise InputError(f"--scenes must be at least 1, got {n_scenes}")
    paths = []
    for suite in available_suites():
        for spec in load_suite(suite)[:n_scenes]:
            with SimWorld(spec, camera=CameraConfig(noise=noise), seed=seed) as world:
                n_red = sum(info.fully_red for info in world.objects.values())
                title = f"{suite}[{spec.index}] {spec.task}: {len(world.objects)} objects, {n_red} fully red"
                paths.append(write_panel(world.render(), out / f"{suite}-{spec.index:03d}.png", title))
    return paths


def run(args: argparse.Namespace) -> int:
    from objcomp_replay.errors import InputError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a folder")
    for path in write_scene_panels(out, args.scenes, args.seed, args.noise):
        print(path)
    return 0
