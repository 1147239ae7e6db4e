"""A scene is its settled state: the stored pile every machine starts from.

A suite's JSON is a recipe (objects, drop seed, drop radius). Dropping and settling the pile at
run time gives the same pile twice on one machine but not on another CPU: pybullet's contact
solver and the libm beneath it round differently, and over a thousand settle steps 8 of 60
``search-v2`` piles came to rest hiding other objects on a second x86-64 CPU model. So each scene
of a suite whose pile is seeded by the scene alone (``drop_seed``: the v2 suites) stores the state
its recipe settled into, measured once here: every body's pose and velocity (the world's
``snapshot`` layout), the step count (camera noise is keyed on it), the re-drops it took and the
hidden-object annotation measured on that state. ``SimWorld`` restores it instead of dropping
whenever the stored recipe key matches the spec, so every machine starts from the same bits.

v1 and training suites are not stored: their pile depends on the episode's world seed as well
(no ``drop_seed``), so "the" state of a scene does not exist; they are training data, dropped at
run time as before.

Files: ``datasets/scenes/settled/<suite>.json``, written by
``python -m objcomp_replay.sim.make_suites --settled --suite search-v2 --suite clearing-v2 --workers 2``.
Floats are written with Python's shortest round-trip repr, so the file restores bit for bit.
Storing the state chooses nothing: the recipes, seeds and indices are the committed ones, and
every scene is stored (none dropped or replaced).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.sim.scene_spec import SCENES_DIR, SceneSpec

SETTLED_DIR = SCENES_DIR / "settled"
FORMAT = 1
#: measuring re-drops what landed outside the workspace up to this many times, not the run-time
#: 10: on a second CPU search-v2 scene 98 did not come to rest inside the workspace within 10
#: re-drops although it did on the generator's machine. The re-drop loop is deterministic, so a
#: larger budget changes nothing for a scene that settles sooner, and keeps every committed
#: scene (none dropped or replaced); the re-drops each scene took are stored with it.
MEASURE_MAX_REDROPS = 40


@dataclass(frozen=True)
class SettledScene:
    """One scene's stored start: the snapshot array, how it was reached, what it hides."""

    index: int
    recipe: str  # recipe_key of the spec it was measured from
    state: np.ndarray  # SimWorld.snapshot() layout
    redrops: int
    annotation: dict[str, Any]


def recipe_key(spec: SceneSpec) -> str:
    """A digest of everything that decides the pile (objects, seeds, radius; not the annotation),
    so an edited or hand-made spec never gets another scene's state."""
    d = spec.to_dict()
    d.pop("annotation", None)
    blob = json.dumps({"suite": spec.suite, **d}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def settled_path(suite: str, folder: Path | None = None) -> Path:
    return (SETTLED_DIR if folder is None else Path(folder)) / f"{suite}.json"


@lru_cache(maxsize=8)
def _load(path: str) -> dict[int, SettledScene]:
    try:
        data = json.loads(Path(path).read_text())
        if data.get("format") != FORMAT:
            raise InputError(f"settled scene file {path} has format {data.get('format')!r}, "
                             f"this code reads {FORMAT}")
        return {int(s["index"]): SettledScene(index=int(s["index"]), recipe=str(s["recipe"]),
                                              state=np.array(s["state"], dtype=np.float64),
                                              redrops=int(s["redrops"]),
                                              annotation=dict(s["annotation"]))
                for s in data["scenes"]}
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise InputError(f"settled scene file {path} is malformed: {exc}") from exc


def stored_scene(spec: SceneSpec, folder: Path | None = None) -> SettledScene | None:
    """The stored start of ``spec`` if its suite has one for this index and recipe, else None."""
    if spec.drop_seed is None:
        return None
    path = settled_path(spec.suite, folder)
    if not path.is_file():
        return None
    stored = _load(str(path)).get(int(spec.index))
    if stored is None or stored.recipe != recipe_key(spec):
        return None
    return stored


def measure_scene(spec: SceneSpec) -> dict[str, Any]:
    """Drop and settle ``spec`` from its recipe here, and describe the state it came to rest in."""
    from objcomp_replay.sim.camera import CameraConfig
    from objcomp_replay.sim.visibility import scene_visibility, visibility_annotation
    from objcomp_replay.sim.world import SimWorld

    with SimWorld(spec, camera=CameraConfig(), seed=0, restore_settled=False,
                  max_redrops=MEASURE_MAX_REDROPS) as world:
        state = world.snapshot()  # aligned: the world now holds exactly these bits
        vis = scene_visibility(world)
        ann = visibility_annotation(vis)
        ann["visible_px"] = {v.name: v.visible_px for v in vis}
        ann["alone_px"] = {v.name: v.alone_px for v in vis}
        ann["at_rest"] = bool(world.at_rest())
        ann["all_on_table"] = sorted(world.on_table()) == sorted(world.objects)
        return {"index": spec.index, "recipe": recipe_key(spec), "redrops": int(world.redrops),
                "state": [float(v) for v in state], "annotation": ann}


def _measure(args: tuple[str, int, str]) -> dict[str, Any]:
    """One scene, cached as its own file so an interrupted or failed run loses no finished scene."""
    from objcomp_replay.sim.scene_spec import load_scene

    suite, index, cache = args
    path = Path(cache) / f"{suite}-{index:04d}.json"
    if path.is_file():
        return dict(json.loads(path.read_text()))
    scene = measure_scene(load_scene(suite, index))
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(scene))
    tmp.replace(path)
    return scene


def write_settled(suite: str, workers: int = 1, folder: Path | None = None) -> Path:
    """Measure every scene of ``suite`` and write its settled file (scenes are independent, so
    any number of workers writes the same file; finished scenes are kept in
    ``<folder>/.cache`` until the file is written, so a re-run resumes)."""
    from objcomp_replay.sim.scene_spec import load_suite

    specs = load_suite(suite)
    cache = settled_path(suite, folder).parent / ".cache"
    cache.mkdir(parents=True, exist_ok=True)
    jobs = [(suite, s.index, str(cache)) for s in specs]
    if workers <= 1:
        scenes = [_measure(j) for j in jobs]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=workers,
                                 mp_context=multiprocessing.get_context("spawn")) as pool:
            scenes = list(pool.map(_measure, jobs))
    out = settled_path(suite, folder)
    out.parent.mkdir(parents=True, exist_ok=True)
    doc = {"suite": suite, "format": FORMAT, "pybullet": metadata.version("pybullet"),
           "numpy": metadata.version("numpy"),
           "note": "settled start of every scene, measured once from its recipe by "
                   "objcomp_replay.sim.settled; SimWorld restores it instead of dropping",
           "scenes": scenes}
    out.write_text(json.dumps(doc, indent=0) + "\n")
    for j in jobs:
        (cache / f"{suite}-{j[1]:04d}.json").unlink(missing_ok=True)
    _load.cache_clear()
    return out
