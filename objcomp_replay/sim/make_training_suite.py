"""Write the training-only scene suite ``datasets/scenes/training/training-v1.json``.

The pair model learns from simulation only, and the Duplo-sized suites teach it that "far apart
means a different object": on real household scenes (OSD: boxes and cylinders of 5-25 cm) the
same-object pairs then get low probabilities. This suite holds household-sized boxes and
cylinders, few per scene and dropped close together so they touch and stack, mixed with a few
toy bricks so the small scale stays represented; training paints the big objects with printed
textures (``objcomp_replay.sim.household_textures``). It is for training only: no task, no
benchmark and no evaluation reads it (run ``python -m objcomp_replay.sim.make_training_suite``;
``train-pair-model --suites clearing-v1,search-v1,training-v1 --textured-suites training-v1``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from objcomp_replay.sim.make_suites import ALL_BRICK_COLORS, _brick, _composite
from objcomp_replay.sim.scene_spec import COLORS, SCENES_DIR, ObjectSpec

SUITE = "training-v1"
#: training-only suites live apart from the published ones, which demos and benchmarks iterate
TRAINING_SCENES_DIR = SCENES_DIR / "training"
BOX_MESHES = ("box_6cm", "box_9cm", "box_12cm", "bar_15cm")
HOUSEHOLD_COLORS = tuple(COLORS)


def _big_cylinder(rng: np.random.Generator, name: str) -> ObjectSpec:
    """A can or a jar: radius 2.5-5 cm, height 6-16 cm."""
    return ObjectSpec(kind="cylinder", name=name, color=str(rng.choice(HOUSEHOLD_COLORS)),
                      radius=round(float(rng.uniform(0.025, 0.05)), 4),
                      height=round(float(rng.uniform(0.06, 0.16)), 4))


def _box(rng: np.random.Generator, name: str) -> ObjectSpec:
    return ObjectSpec(kind="mesh", name=name, color=str(rng.choice(HOUSEHOLD_COLORS)),
                      mesh=str(rng.choice(BOX_MESHES, p=[0.3, 0.3, 0.2, 0.2])))


def training_scene_objects(rng: np.random.Generator) -> list[ObjectSpec]:
    """2-5 household objects (boxes and cylinders) plus 0-3 toy bricks or composites."""
    objs: list[ObjectSpec] = []
    for _ in range(int(rng.integers(2, 6))):
        name = f"household_{len(objs)}"
        objs.append(_box(rng, name) if rng.random() < 0.6 else _big_cylinder(rng, name))
    for _ in range(int(rng.integers(0, 4))):
        if rng.random() < 0.5:
            objs.append(_brick(rng, str(rng.choice(ALL_BRICK_COLORS)), f"brick_{len(objs)}"))
        else:
            k = int(rng.integers(2, 4))
            colors = [str(c) for c in rng.choice(ALL_BRICK_COLORS, size=k, replace=False)]
            objs.append(_composite(rng, colors, f"composite_{len(objs)}"))
    return objs


def _settles(scene: dict) -> bool:
    """Whether the scene comes to rest inside the workspace (world seed 0, the training seed)."""
    from objcomp_replay.sim.camera import CameraConfig
    from objcomp_replay.sim.scene_spec import SceneSpec
    from objcomp_replay.sim.world import SimError, SimWorld

    try:
        with SimWorld(SceneSpec.from_dict(SUITE, scene), camera=CameraConfig(320, 240), seed=0):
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
            if _settles(scene):
                break
        else:
            raise RuntimeError(f"no settling draw for training scene {index} in 20 attempts")
        scenes.append(scene)
    return {"suite": SUITE, "task": "clearing", "generator": "objcomp_replay.sim.make_training_suite",
            "base_seed": base_seed, "scenes": scenes}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=TRAINING_SCENES_DIR)
    ap.add_argument("--scenes", type=int, default=60)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    suite = make_training_suite(args.scenes)
    path = args.out / f"{SUITE}.json"
    path.write_text(json.dumps(suite, indent=1) + "\n")
    print(f"wrote {path} ({len(suite['scenes'])} scenes)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
