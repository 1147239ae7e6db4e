"""Write the scene suites ``datasets/scenes/{clearing-v1,search-v1}.json``.

The suites are data so that scenes are stable across code changes; this script is how they were
made (run ``python -m objcomp_replay.sim.make_suites``). A new mix is a new suite name (``-v2``),
never an edit of a published one: recordings refer to scenes by suite and index.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from objcomp_replay.sim.scene_spec import BRICK_HEIGHT, BRICK_SIZES, SCENES_DIR, ObjectSpec, PartSpec

NON_RED = ("green", "blue", "yellow", "white")
ALL_BRICK_COLORS = ("red",) + NON_RED


def _brick(rng: np.random.Generator, color: str, name: str) -> ObjectSpec:
    size = str(rng.choice(list(BRICK_SIZES), p=[0.7, 0.3]))
    return ObjectSpec(kind="brick", name=name, parts=[PartSpec(size=size, color=color)])


def _composite(rng: np.random.Generator, colors: list[str], name: str) -> ObjectSpec:
    """Bricks fused like a child builds: each next brick on top of (shifted) or beside the last."""
    parts = [PartSpec(size=str(rng.choice(["2x1", "2x2"], p=[0.75, 0.25])), color=colors[0])]
    x = z = 0.0
    for color in colors[1:]:
        size = str(rng.choice(["2x1", "2x2"], p=[0.75, 0.25]))
        if rng.random() < 0.6:  # stacked, shifted by half a brick or crossed
            z += BRICK_HEIGHT
            rotated = bool(rng.random() < 0.3)
            x += float(rng.choice([-0.016, 0.0, 0.016])) if not rotated else 0.0
        else:  # beside, touching along the long axis
            rotated = False
            x += BRICK_SIZES[parts[-1].size][0] / 2 + BRICK_SIZES[size][0] / 2
        parts.append(PartSpec(size=size, color=color, offset=(round(x, 4), 0.0, round(z, 4)),
                              rotated=rotated))
    return ObjectSpec(kind="composite", name=name, parts=parts)


def _cylinder(rng: np.random.Generator, color: str, name: str) -> ObjectSpec:
    return ObjectSpec(kind="cylinder", name=name, color=color,
                      radius=round(float(rng.uniform(0.012, 0.02)), 4),
                      height=round(float(rng.uniform(0.025, 0.05)), 4))


def _mesh(rng: np.random.Generator, color: str, name: str) -> ObjectSpec:
    return ObjectSpec(kind="mesh", name=name, color=color,
                      mesh=str(rng.choice(["duck", "teddy", "lego", "mug"])))


def search_scene_objects(rng: np.random.Generator) -> list[ObjectSpec]:
    """Fully red objects, composites with a red part, and non-red distractors (paper 6.3)."""
    n = int(rng.integers(8, 16))
    n_red = int(rng.integers(2, 5))
    n_red_comp = int(rng.integers(2, 5))
    objs: list[ObjectSpec] = []
    for _ in range(n_red):
        kind = rng.choice(["brick", "cylinder", "mesh"], p=[0.6, 0.25, 0.15])
        name = f"red_{kind}_{len(objs)}"
        if kind == "brick":
            objs.append(_brick(rng, "red", name))
        elif kind == "cylinder":
            objs.append(_cylinder(rng, "red", name))
        else:
            objs.append(ObjectSpec(kind="mesh", name=name, color="red", mesh="lego"))
    for _ in range(n_red_comp):
        k = int(rng.integers(2, 5))
        others = list(rng.choice(NON_RED, size=k - 1, replace=False))
        colors = ["red"] + others
        rng.shuffle(colors)
        objs.append(_composite(rng, [str(c) for c in colors], f"composite_{len(objs)}"))
    while len(objs) < n:
        kind = rng.choice(["brick", "composite", "cylinder", "mesh"], p=[0.35, 0.2, 0.2, 0.25])
        name = f"{kind}_{len(objs)}"
        if kind == "brick":
            objs.append(_brick(rng, str(rng.choice(NON_RED)), name))
        elif kind == "composite":
            k = int(rng.integers(2, 4))
            objs.append(_composite(rng, [str(c) for c in rng.choice(NON_RED, size=k, replace=False)], name))
        elif kind == "cylinder":
            objs.append(_cylinder(rng, str(rng.choice(NON_RED)), name))
        else:
            objs.append(_mesh(rng, str(rng.choice(NON_RED + ("brown",))), name))
    order = rng.permutation(len(objs))
    return [objs[i] for i in order]


def clearing_scene_objects(rng: np.random.Generator) -> list[ObjectSpec]:
    """A pile of toy bricks, single and fused (paper 6.2)."""
    n = int(rng.integers(8, 16))
    objs: list[ObjectSpec] = []
    for i in range(n):
        if rng.random() < 0.6:
            objs.append(_brick(rng, str(rng.choice(ALL_BRICK_COLORS)), f"brick_{i}"))
        else:
            k = int(rng.integers(2, 5))
            colors = [str(c) for c in rng.choice(ALL_BRICK_COLORS, size=k, replace=False)]
            objs.append(_composite(rng, colors, f"composite_{i}"))
    return objs


def make_suite(name: str, task: str, n_scenes: int, base_seed: int) -> dict:
    scenes = []
    for index in range(n_scenes):
        rng = np.random.default_rng([base_seed, index])
        objects = search_scene_objects(rng) if task == "search" else clearing_scene_objects(rng)
        scenes.append({"index": index, "task": task, "seed": int(rng.integers(0, 2**31 - 1)),
                       "drop_radius": 0.14 if task == "search" else 0.09,
                       "objects": [o.to_dict() for o in objects]})
    return {"suite": name, "task": task, "generator": "objcomp_replay.sim.make_suites",
            "base_seed": base_seed, "scenes": scenes}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=SCENES_DIR)
    ap.add_argument("--scenes", type=int, default=60)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, task, seed in (("clearing-v1", "clearing", 1001), ("search-v1", "search", 2002)):
        suite = make_suite(name, task, args.scenes, seed)
        path = args.out / f"{name}.json"
        path.write_text(json.dumps(suite, indent=1) + "\n")
        print(f"wrote {path} ({len(suite['scenes'])} scenes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
