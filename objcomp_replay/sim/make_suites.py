"""Write every scene suite: ``datasets/scenes/{clearing,search}-v{1,2}.json`` and the training-only
``datasets/scenes/training/training-v1.json``.

The suites are data so that scenes are stable across code changes; this script is how they were
made (``python -m objcomp_replay.sim.make_suites [--suite NAME]``). A new mix is a new suite name,
never an edit of a published one: recordings refer to scenes by suite and index.

- ``clearing-v1``, ``search-v1`` (60 scenes): the first suites; the shipped pair model trained on
  their scenes 0-49, so they are *training* suites now.
- ``training-v1``: household-sized boxes and cans for the pair model only (see
  ``training_scene_objects``).
- ``clearing-v2``, ``search-v2`` (120 scenes): held-out *evaluation* suites after the paper's
  section 6 (``clearing_v2_objects``, ``search_v2_objects``). Each draw is dropped once here with
  its own ``drop_seed`` (so the pile is the same for every episode seed and method), kept only if
  it settles at rest inside the workspace with every object on the table, and annotated with which
  objects the initial view hides (``objcomp_replay.sim.visibility``). No model trains on them
  (``train-pair-model`` refuses them) and they were written before any method ran on them.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np

from objcomp_replay.sim.scene_spec import (BRICK_HEIGHT, BRICK_SIZES, COLORS, SCENES_DIR, ObjectSpec,
                                           PartSpec, Vec3)

NON_RED = ("green", "blue", "yellow", "white")
ALL_BRICK_COLORS = ("red",) + NON_RED


def _brick(rng: np.random.Generator, color: str, name: str) -> ObjectSpec:
    size = str(rng.choice(["2x1", "2x2"], p=[0.7, 0.3]))  # the v1 sizes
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


def _toy(rng: np.random.Generator, p_brick: float, max_parts: int, index: int) -> ObjectSpec:
    """A single v1 brick (probability ``p_brick``) or a composite of 2..max_parts - 1 bricks."""
    if rng.random() < p_brick:
        return _brick(rng, str(rng.choice(ALL_BRICK_COLORS)), f"brick_{index}")
    k = int(rng.integers(2, max_parts))
    colors = [str(c) for c in rng.choice(ALL_BRICK_COLORS, size=k, replace=False)]
    return _composite(rng, colors, f"composite_{index}")


def clearing_scene_objects(rng: np.random.Generator) -> list[ObjectSpec]:
    """A pile of toy bricks, single and fused (paper 6.2)."""
    return [_toy(rng, 0.6, 5, i) for i in range(int(rng.integers(8, 16)))]


def make_suite(name: str, task: str, n_scenes: int, base_seed: int) -> dict:
    """A v1 suite: objects only, the drop depends on the episode seed (kept as first written)."""
    scenes = []
    for index in range(n_scenes):
        rng = np.random.default_rng([base_seed, index])
        objects = search_scene_objects(rng) if task == "search" else clearing_scene_objects(rng)
        scenes.append({"index": index, "task": task, "seed": int(rng.integers(0, 2**31 - 1)),
                       "drop_radius": 0.14 if task == "search" else 0.09,
                       "objects": [o.to_dict() for o in objects]})
    return {"suite": name, "task": task, "generator": "objcomp_replay.sim.make_suites",
            "base_seed": base_seed, "scenes": scenes}


# --- training-v1: household sizes for the pair model only -------------------------------------------

TRAINING_SUITE = "training-v1"
#: training-only suites live apart from the published ones, which demos and benchmarks iterate
TRAINING_SCENES_DIR = SCENES_DIR / "training"
BOX_MESHES = ("box_6cm", "box_9cm", "box_12cm", "bar_15cm")
HOUSEHOLD_COLORS = tuple(COLORS)


def _big_cylinder(rng: np.random.Generator, name: str) -> ObjectSpec:
    """A can or a jar: radius 2.5-5 cm, height 6-16 cm."""
    return ObjectSpec(kind="cylinder", name=name, color=str(rng.choice(HOUSEHOLD_COLORS)),
                      radius=round(float(rng.uniform(0.025, 0.05)), 4),
                      height=round(float(rng.uniform(0.06, 0.16)), 4))


def _box_mesh(rng: np.random.Generator, name: str) -> ObjectSpec:
    return ObjectSpec(kind="mesh", name=name, color=str(rng.choice(HOUSEHOLD_COLORS)),
                      mesh=str(rng.choice(BOX_MESHES, p=[0.3, 0.3, 0.2, 0.2])))


def training_scene_objects(rng: np.random.Generator) -> list[ObjectSpec]:
    """2-5 household objects (boxes and cylinders) plus 0-3 toy bricks or composites.

    The Duplo-sized suites teach a pair model that "far apart means a different object"; on real
    household scenes (OSD: boxes and cylinders of 5-25 cm) same-object pairs then get low
    probabilities. These few big objects, dropped close so they touch and stack, and painted with
    printed textures at training time, give it same-object pairs across labels and faces.
    """
    objs: list[ObjectSpec] = []
    for _ in range(int(rng.integers(2, 6))):
        name = f"household_{len(objs)}"
        objs.append(_box_mesh(rng, name) if rng.random() < 0.6 else _big_cylinder(rng, name))
    for _ in range(int(rng.integers(0, 4))):
        objs.append(_toy(rng, 0.5, 4, len(objs)))
    return objs


def _settles(suite: str, scene: dict) -> bool:
    """Whether the scene comes to rest inside the workspace (world seed 0, the training seed)."""
    from objcomp_replay.sim.camera import CameraConfig
    from objcomp_replay.sim.scene_spec import SceneSpec
    from objcomp_replay.sim.world import SimError, SimWorld

    try:
        with SimWorld(SceneSpec.from_dict(suite, scene), camera=CameraConfig(320, 240), seed=0):
            return True
    except SimError:
        return False


def make_training_suite(n_scenes: int, base_seed: int = 3003) -> dict:
    """Scenes drawn from (base_seed, index, attempt); a draw whose big objects do not fit the
    workspace after the drop is replaced by the next attempt, so every scene builds."""
    scenes = []
    for index in range(n_scenes):
        for attempt in range(20):
            rng = np.random.default_rng([base_seed, index, attempt])
            objects = training_scene_objects(rng)
            scene = {"index": index, "task": "clearing", "seed": int(rng.integers(0, 2**31 - 1)),
                     "drop_radius": round(float(rng.uniform(0.06, 0.11)), 3),
                     "objects": [o.to_dict() for o in objects]}
            if _settles(TRAINING_SUITE, scene):
                break
        else:
            raise RuntimeError(f"no settling draw for training scene {index} in 20 attempts")
        scenes.append(scene)
    return {"suite": TRAINING_SUITE, "task": "clearing", "generator": "objcomp_replay.sim.make_suites",
            "base_seed": base_seed, "scenes": scenes}


# --- v2: the held-out evaluation suites ------------------------------------------------------------

V2_SCENES = 120
#: the colours of household packaging other than red (brown: cardboard)
HOUSEHOLD_NON_RED = NON_RED + ("brown",)


def _r(x: float) -> float:
    return round(float(x), 4)


def _box(rng: np.random.Generator, name: str, color: str, dims: Sequence[float] | np.ndarray, *,
         upright: bool = False, textured: bool = False) -> ObjectSpec:
    return ObjectSpec(kind="box", name=name, color=color, dims=cast(Vec3, tuple(_r(d) for d in dims)),
                      upright=upright,
                      texture_seed=int(rng.integers(0, 2**31 - 1)) if textured else -1)


def _tall_occluder(rng: np.random.Generator, name: str) -> ObjectSpec:
    """A cereal box, a can or a cup standing up (10-18 cm): what hides small objects in the paper's
    scenes ("a white cup fully occludes a red cup"); never red, so it is itself no target."""
    color = str(rng.choice(HOUSEHOLD_NON_RED))
    kind = str(rng.choice(["box", "can", "cup"], p=[0.4, 0.3, 0.3]))
    if kind == "box":
        return _box(rng, name, color, (rng.uniform(0.05, 0.09), rng.uniform(0.04, 0.07),
                                       rng.uniform(0.12, 0.18)), upright=True,
                    textured=bool(rng.random() < 0.5))
    if kind == "can":
        return ObjectSpec(kind="cylinder", name=name, color=color, upright=True,
                          radius=_r(rng.uniform(0.028, 0.04)), height=_r(rng.uniform(0.10, 0.15)))
    return ObjectSpec(kind="cup", name=name, color=color, upright=True,
                      radius=_r(rng.uniform(0.035, 0.045)), height=_r(rng.uniform(0.09, 0.12)))


def _small_red(rng: np.random.Generator, name: str) -> ObjectSpec:
    """A small fully red object (a target): brick, cup, can, box or bar of 2-8 cm."""
    kind = str(rng.choice(["brick", "cup", "can", "box", "bar"], p=[0.3, 0.2, 0.2, 0.15, 0.15]))
    if kind == "brick":
        return _brick(rng, "red", name)
    if kind == "cup":
        return ObjectSpec(kind="cup", name=name, color="red", upright=bool(rng.random() < 0.7),
                          radius=_r(rng.uniform(0.022, 0.03)), height=_r(rng.uniform(0.045, 0.07)))
    if kind == "can":
        return ObjectSpec(kind="cylinder", name=name, color="red", upright=bool(rng.random() < 0.5),
                          radius=_r(rng.uniform(0.015, 0.025)), height=_r(rng.uniform(0.03, 0.07)))
    if kind == "box":
        return _box(rng, name, "red", rng.uniform(0.03, 0.05, size=3))
    return _box(rng, name, "red", (rng.uniform(0.08, 0.12), rng.uniform(0.02, 0.03),
                                   rng.uniform(0.015, 0.025)))


def _distractor(rng: np.random.Generator, name: str) -> ObjectSpec:
    """A non-red household object: box (plain or printed), bar, can, cup, brick or pybullet mesh."""
    color = str(rng.choice(HOUSEHOLD_NON_RED))
    kind = str(rng.choice(["box", "bar", "can", "cup", "brick", "mesh"],
                          p=[0.25, 0.15, 0.15, 0.15, 0.15, 0.15]))
    if kind == "box":
        return _box(rng, name, color, rng.uniform(0.03, 0.08, size=3),
                    textured=bool(rng.random() < 0.5))
    if kind == "bar":
        return _box(rng, name, color, (rng.uniform(0.08, 0.15), rng.uniform(0.02, 0.035),
                                       rng.uniform(0.015, 0.03)), textured=bool(rng.random() < 0.3))
    if kind == "can":
        return ObjectSpec(kind="cylinder", name=name, color=color, upright=bool(rng.random() < 0.5),
                          radius=_r(rng.uniform(0.015, 0.035)), height=_r(rng.uniform(0.03, 0.09)))
    if kind == "cup":
        return ObjectSpec(kind="cup", name=name, color=color, upright=bool(rng.random() < 0.7),
                          radius=_r(rng.uniform(0.025, 0.04)), height=_r(rng.uniform(0.05, 0.09)))
    if kind == "brick":
        return _brick(rng, color if color != "brown" else "white", name)
    return _mesh(rng, color, name)


def search_v2_objects(rng: np.random.Generator) -> list[ObjectSpec]:
    """Paper 6.3: household objects differing in size, colour and texture, shaken and dumped.

    9-14 objects: 2-3 tall occluders, 2-4 small fully red targets, 1-3 composites with one red
    part (a red-looking patch that is not a fully red object), the rest non-red distractors.
    """
    n = int(rng.integers(9, 15))
    objs: list[ObjectSpec] = []
    for _ in range(int(rng.integers(2, 4))):
        objs.append(_tall_occluder(rng, f"occluder_{len(objs)}"))
    for _ in range(int(rng.integers(2, 5))):
        objs.append(_small_red(rng, f"red_{len(objs)}"))
    for _ in range(int(rng.integers(1, 4))):
        k = int(rng.integers(2, 4))
        colors = ["red"] + [str(c) for c in rng.choice(NON_RED, size=k - 1, replace=False)]
        rng.shuffle(colors)
        objs.append(_composite_v2(rng, colors, f"composite_{len(objs)}"))
    while len(objs) < n:
        objs.append(_distractor(rng, f"object_{len(objs)}"))
    order = rng.permutation(len(objs))
    return [objs[i] for i in order]


def _part_box(part: PartSpec) -> tuple[np.ndarray, np.ndarray]:
    length, width = BRICK_SIZES[part.size]
    if part.rotated:
        length, width = width, length
    half = np.array([length / 2, width / 2, BRICK_HEIGHT / 2])
    c = np.array(part.offset)
    return c - half, c + half


def _overlaps(a: PartSpec, b: PartSpec) -> bool:
    lo_a, hi_a = _part_box(a)
    lo_b, hi_b = _part_box(b)
    return bool(np.all(np.minimum(hi_a, hi_b) - np.maximum(lo_a, lo_b) > 1e-4))


def _composite_v2(rng: np.random.Generator, colors: list[str], name: str) -> ObjectSpec:
    """Bricks of several shapes fused in 3D: each next brick goes on top of (shifted, often crossed),
    or beside (along x or y, touching) a random earlier brick, giving stacks, L, T and step shapes
    rather than only straight rows; a placement that would intersect an earlier brick is redrawn."""
    sizes = list(BRICK_SIZES)
    size_p = [0.35, 0.3, 0.2, 0.15]
    parts = [PartSpec(size=str(rng.choice(sizes, p=size_p)), color=colors[0])]
    for color in colors[1:]:
        for _ in range(20):
            size = str(rng.choice(sizes, p=size_p))
            base = parts[int(rng.integers(len(parts)))]
            rotated = bool(rng.random() < 0.4)
            bl, bh = _part_box(base)
            length, width = BRICK_SIZES[size]
            if rotated:
                length, width = width, length
            if rng.random() < 0.55:  # on top, shifted by a stud or so
                off = np.array(base.offset) + [rng.choice([-0.016, -0.008, 0.0, 0.008, 0.016]),
                                               rng.choice([-0.016, 0.0, 0.016]), BRICK_HEIGHT]
            else:  # beside: touching a side face, at the same height
                axis = int(rng.integers(2))
                sign = float(rng.choice([-1.0, 1.0]))
                off = np.array(base.offset, dtype=float)
                ext = (length, width)[axis] / 2
                off[axis] = (bh[axis] + ext) if sign > 0 else (bl[axis] - ext)
                off[1 - axis] += float(rng.choice([-0.008, 0.0, 0.008]))
            cand = PartSpec(size=size, color=color, offset=cast(Vec3, tuple(_r(v) for v in off)), rotated=rotated)
            if not any(_overlaps(cand, q) for q in parts):
                parts.append(cand)
                break
    return ObjectSpec(kind="composite" if len(parts) > 1 else "brick", name=name, parts=parts)


def clearing_v2_objects(rng: np.random.Generator) -> list[ObjectSpec]:
    """Paper 6.2: toy bricks of several shapes shaken in a box and emptied into a pile.

    10-16 objects: single bricks of four sizes (2x1 to 2x4) and fused multi-colour composites of
    2-4 bricks built in 3D, so that touching and stacked bricks of different objects look alike.
    """
    n = int(rng.integers(10, 17))
    objs: list[ObjectSpec] = []
    for i in range(n):
        if rng.random() < 0.45:
            size = str(rng.choice(list(BRICK_SIZES), p=[0.35, 0.3, 0.2, 0.15]))
            color = str(rng.choice(ALL_BRICK_COLORS))
            objs.append(ObjectSpec(kind="brick", name=f"brick_{i}",
                                   parts=[PartSpec(size=size, color=color)]))
        else:
            k = int(rng.integers(2, 5))
            colors = [str(c) for c in rng.choice(ALL_BRICK_COLORS, size=k, replace=False)]
            objs.append(_composite_v2(rng, colors, f"composite_{i}"))
    return objs


def _settle_and_annotate(suite: str, scene: dict) -> dict | None:
    """The scene's annotation if it settles at rest inside the workspace with every object on the
    table (the paper repeated a dump that left an object outside), else None."""
    from objcomp_replay.sim.camera import CameraConfig
    from objcomp_replay.sim.scene_spec import SceneSpec
    from objcomp_replay.sim.visibility import scene_visibility, visibility_annotation
    from objcomp_replay.sim.world import SimError, SimWorld

    try:
        with SimWorld(SceneSpec.from_dict(suite, scene), camera=CameraConfig(), seed=0,
                      restore_settled=False) as world:
            if not world.at_rest() or sorted(world.on_table()) != sorted(world.objects):
                return None
            ann = visibility_annotation(scene_visibility(world))
            ann["redrops"] = int(world.redrops)
            return ann
    except SimError:
        return None


def v2_recipe(task: str, base_seed: int, index: int, attempt: int) -> dict:
    """The recipe of draw ``attempt`` of scene ``index`` (numpy's generator alone: the same on
    every machine, unlike the settle that decides which attempt is kept)."""
    draw = search_v2_objects if task == "search" else clearing_v2_objects
    rng = np.random.default_rng([base_seed, index, attempt])
    objects = draw(rng)
    return {"index": index, "task": task, "seed": int(rng.integers(0, 2**31 - 1)),
            "drop_radius": round(float(rng.uniform(0.11, 0.14) if task == "search"
                                       else rng.uniform(0.05, 0.08)), 3),
            "drop_seed": int(rng.integers(0, 2**31 - 1)),
            "objects": [o.to_dict() for o in objects]}


def v2_scene(name: str, task: str, base_seed: int, index: int, attempts: int = 20) -> dict:
    """Scene ``index``: the first draw from (base_seed, index, attempt) that settles."""
    for attempt in range(attempts):
        scene = v2_recipe(task, base_seed, index, attempt)
        ann = _settle_and_annotate(name, scene)
        if ann is not None:
            ann["attempt"] = attempt
            scene["annotation"] = ann
            return scene
    raise RuntimeError(f"no settling draw for {name} scene {index} in {attempts} attempts")


def make_v2_suite(name: str, task: str, n_scenes: int, base_seed: int, workers: int = 1) -> dict:
    """Every scene by ``v2_scene``; scenes are independent, so ``workers`` processes give the
    same file as one."""
    args = [(name, task, base_seed, i) for i in range(n_scenes)]
    if workers <= 1:
        scenes = [v2_scene(*a) for a in args]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            scenes = list(pool.map(v2_scene, *zip(*args)))
    return {"suite": name, "task": task, "generator": "objcomp_replay.sim.make_suites",
            "base_seed": base_seed, "role": "evaluation", "scenes": scenes}


def _v2_builder(name: str, task: str, base_seed: int) -> Callable[[int, int], dict]:
    """The builder(n_scenes, workers) of one v2 suite (a named function: mypy cannot type a
    lambda with a default argument)."""
    def build(n_scenes: int, workers: int = 1) -> dict:
        return make_v2_suite(name, task, n_scenes, base_seed, workers)
    return build


#: every suite this script writes: name -> (task, builder(n_scenes) -> suite dict, default size,
#: folder)
SUITES: dict[str, tuple[str, Callable[..., Any], int, Path]] = {
    "clearing-v1": ("clearing", lambda n: make_suite("clearing-v1", "clearing", n, 1001), 60,
                    SCENES_DIR),
    "search-v1": ("search", lambda n: make_suite("search-v1", "search", n, 2002), 60, SCENES_DIR),
    TRAINING_SUITE: ("clearing", lambda n: make_training_suite(n), 60, TRAINING_SCENES_DIR),
    "clearing-v2": ("clearing", _v2_builder("clearing-v2", "clearing", 4004),
                    V2_SCENES, SCENES_DIR),
    "search-v2": ("search", _v2_builder("search-v2", "search", 5005),
                  V2_SCENES, SCENES_DIR),
}


def write_suite(name: str, out: Path | None = None, n_scenes: int | None = None,
                workers: int = 1) -> Path:
    _, build, default_n, folder = SUITES[name]
    folder = folder if out is None else Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    n = default_n if n_scenes is None else n_scenes
    suite = build(n, workers) if name.endswith("-v2") else build(n)
    path = folder / f"{name}.json"
    path.write_text(json.dumps(suite, indent=1) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None, help="folder (default: each suite's own)")
    ap.add_argument("--suite", action="append", choices=list(SUITES),
                    help="suite to write (repeatable; default: clearing-v1 and search-v1)")
    ap.add_argument("--scenes", type=int, default=None, help="scenes per suite (default: its size)")
    ap.add_argument("--workers", type=int, default=1, help="processes for the v2 suites' drops")
    ap.add_argument("--settled", action="store_true",
                    help="instead of writing recipes, measure and store the settled start of every "
                    "scene of each --suite (objcomp_replay.sim.settled)")
    args = ap.parse_args(argv)
    for name in args.suite or ["clearing-v1", "search-v1"]:
        if args.settled:
            from objcomp_replay.sim.settled import write_settled

            path = write_settled(name, workers=args.workers)
        else:
            path = write_suite(name, args.out, args.scenes, args.workers)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
