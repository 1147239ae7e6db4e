"""Scene suites as data: what objects a scene holds, in which colours, and the seed that drops them.

Suites live as JSON in ``datasets/scenes/<suite>.json`` so that a recording can name its scene by
(suite, index) and a reader years later rebuilds exactly the same world; the generator that wrote
them is ``objcomp_replay.sim.make_suites``.
"""

from __future__ import annotations

import copy
import json
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, cast

from objcomp_replay.errors import InputError

Vec3 = tuple[float, float, float]

#: Object kinds a scene may hold (see ``objcomp_replay.sim.objects`` for how each is built).
OBJECT_KINDS = ("brick", "composite", "cylinder", "mesh", "box", "cup")

#: Named colours (RGBA in [0, 1]). Names, not numbers, go into the suites so a reader sees "red".
COLORS: dict[str, tuple[float, float, float, float]] = {
    "red": (0.82, 0.06, 0.06, 1.0),
    "green": (0.10, 0.62, 0.18, 1.0),
    "blue": (0.08, 0.22, 0.80, 1.0),
    "yellow": (0.95, 0.80, 0.08, 1.0),
    "white": (0.92, 0.92, 0.90, 1.0),
    "brown": (0.55, 0.35, 0.18, 1.0),
}

#: Brick footprints in Duplo-like studs -> (length, width) in metres; height is BRICK_HEIGHT.
BRICK_SIZES: dict[str, tuple[float, float]] = {"2x1": (0.032, 0.016), "2x2": (0.032, 0.032),
                                               "2x3": (0.048, 0.032), "2x4": (0.064, 0.032)}
BRICK_HEIGHT = 0.0115

#: pybullet_data meshes that fit the gripper after scaling: name -> (urdf path, global scale).
MESHES: dict[str, tuple[str, float]] = {
    "duck": ("duck_vhacd.urdf", 0.5),
    "teddy": ("teddy_vhacd.urdf", 0.5),
    "lego": ("lego/lego.urdf", 1.0),
    "mug": ("objects/mug.urdf", 0.5),
    # household-sized boxes for the training-only suite (objcomp_replay.sim.make_training_suite)
    "box_6cm": ("cube.urdf", 0.06),
    "box_9cm": ("cube.urdf", 0.09),
    "box_12cm": ("cube.urdf", 0.12),
    "bar_15cm": ("block.urdf", 1.5),
}

SCENES_DIR = Path(__file__).resolve().parents[2] / "datasets" / "scenes"


@dataclass
class PartSpec:
    """One brick of an object: footprint, colour, and its offset from the object's first brick.

    ``offset`` is in the object's frame (metres); ``rotated`` turns the brick 90 degrees about z so
    composites can cross bricks like a child stacking Duplo.
    """

    size: str
    color: str
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotated: bool = False


@dataclass
class ObjectSpec:
    """One object of a scene. Which fields matter depends on ``kind``.

    brick / composite: ``parts`` (one part for a brick, 2-4 of different colours for a composite);
    cylinder: ``radius``, ``height``, ``color``; mesh: ``mesh`` (a key of MESHES) and ``color``;
    box: ``dims`` (x, y, z extents in metres), ``color``; cup: an open cylinder (``radius``,
    ``height``, ``color``) with thin walls, so the camera sees into it and a cup can hide what
    stands behind it. ``upright`` drops the object with a random yaw only (cans, cups and tall
    boxes stand up when poured out of a box more often than a uniform orientation gives);
    ``texture_seed`` >= 0 prints a packaging texture drawn from that seed on it
    (``objcomp_replay.sim.household_textures``).
    """

    kind: str
    name: str = ""
    parts: list[PartSpec] = field(default_factory=list)
    color: str = ""
    radius: float = 0.0
    height: float = 0.0
    mesh: str = ""
    dims: tuple[float, float, float] = (0.0, 0.0, 0.0)
    upright: bool = False
    texture_seed: int = -1

    @property
    def part_colors(self) -> list[str]:
        if self.kind in ("brick", "composite"):
            return [p.color for p in self.parts]
        return [self.color]

    @property
    def fully_red(self) -> bool:
        return all(c == "red" for c in self.part_colors)

    def validate(self) -> None:
        if self.kind not in OBJECT_KINDS:
            raise InputError(f"unknown object kind {self.kind!r}; choose from {', '.join(OBJECT_KINDS)}")
        for c in self.part_colors:
            if c not in COLORS:
                raise InputError(f"object {self.name!r}: unknown colour {c!r}; choose from {', '.join(COLORS)}")
        if self.kind == "brick" and len(self.parts) != 1:
            raise InputError(f"brick {self.name!r} needs exactly one part, got {len(self.parts)}")
        if self.kind == "composite":
            if not 2 <= len(self.parts) <= 4:
                raise InputError(f"composite {self.name!r} needs 2-4 parts, got {len(self.parts)}")
            if len(set(self.part_colors)) != len(self.parts):
                raise InputError(f"composite {self.name!r}: parts must have different colours")
        for p in self.parts:
            if p.size not in BRICK_SIZES:
                raise InputError(f"object {self.name!r}: unknown brick size {p.size!r}")
        if self.kind in ("cylinder", "cup") and not (self.radius > 0 and self.height > 0):
            raise InputError(f"{self.kind} {self.name!r} needs positive radius and height")
        if self.kind == "box" and not (len(self.dims) == 3 and min(self.dims) > 0):
            raise InputError(f"box {self.name!r} needs three positive dims, got {self.dims!r}")
        if self.kind == "mesh" and self.mesh not in MESHES:
            raise InputError(f"object {self.name!r}: unknown mesh {self.mesh!r}; choose from {', '.join(MESHES)}")

    def to_dict(self) -> dict[str, Any]:
        """Fields added for the v2 suites are written only when set, so v1 files stay as written."""
        d = asdict(self)
        for key in _LATER_OBJECT_FIELDS:
            if d[key] == _OBJECT_DEFAULTS[key]:
                del d[key]
        if "dims" in d:
            d["dims"] = list(d["dims"])
        return d

    @staticmethod
    def from_dict(d: dict[str, Any]) -> "ObjectSpec":
        parts = [PartSpec(size=p["size"], color=p["color"], offset=tuple(p.get("offset", (0, 0, 0))),
                          rotated=bool(p.get("rotated", False))) for p in d.get("parts", [])]
        spec = ObjectSpec(kind=d["kind"], name=d.get("name", ""), parts=parts, color=d.get("color", ""),
                          radius=float(d.get("radius", 0.0)), height=float(d.get("height", 0.0)),
                          mesh=d.get("mesh", ""),
                          dims=cast(Vec3, tuple(float(v) for v in d.get("dims", (0.0, 0.0, 0.0)))),
                          upright=bool(d.get("upright", False)),
                          texture_seed=int(d.get("texture_seed", -1)))
        spec.validate()
        return spec


_LATER_OBJECT_FIELDS = ("dims", "upright", "texture_seed")
_OBJECT_DEFAULTS = {"dims": (0.0, 0.0, 0.0), "upright": False, "texture_seed": -1}


@dataclass
class SceneSpec:
    """One scene: its task, its objects, and the seed of the drop (poses are drawn, not stored)."""

    suite: str
    index: int
    task: str
    seed: int
    objects: list[ObjectSpec]
    drop_radius: float = 0.14  # half side of the square the objects are dropped over (metres)
    #: v2 suites: the drop is drawn from this seed alone, so the pile is the same for every
    #: episode seed and every method (paired comparisons) and the hidden-object annotation holds
    #: for all of them; None (v1): the drop also depends on the world seed, as before
    drop_seed: int | None = None
    #: what was measured on the settled pile (v2): per object its visible share of the pixels it
    #: shows alone, which objects are hidden (< 10 %), whether a fully red one is; ``load_suite``
    #: gives the one measured on the stored settled state (sim.settled) where there is one
    annotation: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"index": self.index, "task": self.task, "seed": self.seed,
                             "drop_radius": self.drop_radius}
        if self.drop_seed is not None:
            d["drop_seed"] = self.drop_seed
        d["objects"] = [o.to_dict() for o in self.objects]
        if self.annotation is not None:
            d["annotation"] = self.annotation
        return d

    @staticmethod
    def from_dict(suite: str, d: dict[str, Any]) -> "SceneSpec":
        drop_seed = d.get("drop_seed")
        return SceneSpec(suite=suite, index=int(d["index"]), task=d["task"], seed=int(d["seed"]),
                         objects=[ObjectSpec.from_dict(o) for o in d["objects"]],
                         drop_radius=float(d.get("drop_radius", 0.14)),
                         drop_seed=None if drop_seed is None else int(drop_seed),
                         annotation=d.get("annotation"))


#: Held-out suites that only evaluate: no model trains, tunes or calibrates on them.
EVALUATION_SUITES = ("clearing-v2", "search-v2")


def is_evaluation_suite(name: str) -> bool:
    """Whether ``name`` is an evaluation suite (the listed ones and any later ``*-v2`` suite)."""
    return name in EVALUATION_SUITES or name.endswith("-v2")


def available_suites(scenes_dir: Path = SCENES_DIR) -> list[str]:
    return sorted(p.stem for p in scenes_dir.glob("*.json"))


@lru_cache(maxsize=8)
def _load_suite_cached(path: str, name: str) -> tuple[SceneSpec, ...]:
    try:
        data = json.loads(Path(path).read_text())
        return tuple(SceneSpec.from_dict(name, s) for s in data["scenes"])
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise InputError(f"scene suite {path} is malformed: {exc}") from exc


def _suite_path(name: str, scenes_dir: Path | None) -> tuple[Path, Path]:
    """The suite file and folder of ``name``; InputError listing the suites there are."""
    scenes_dir = SCENES_DIR if scenes_dir is None else Path(scenes_dir)
    path = scenes_dir / f"{name}.json"
    if not path.is_file():
        raise InputError(f"unknown scene suite {name!r}; choose from {', '.join(available_suites(scenes_dir)) or '(none)'}")
    return path, scenes_dir


def _own_copy(spec: SceneSpec, scenes_dir: Path) -> SceneSpec:
    """A caller's own copy of a cached spec (callers may edit it), with the annotation of the
    state the world starts from (``sim.settled``) for the shipped suites, not the generator's
    measurement on the machine that wrote the recipe."""
    spec = copy.deepcopy(spec)
    if scenes_dir == SCENES_DIR:
        from objcomp_replay.sim.settled import stored_scene

        stored = stored_scene(spec)
        if stored is not None:
            spec.annotation = copy.deepcopy(stored.annotation)
    return spec


def load_suite(name: str, scenes_dir: Path | None = None) -> list[SceneSpec]:
    """All scenes of a suite; an unknown name raises InputError listing the suites there are."""
    path, folder = _suite_path(name, scenes_dir)
    return [_own_copy(spec, folder) for spec in _load_suite_cached(str(path), name)]


def load_scene(suite: str, index: int, scenes_dir: Path | None = None) -> SceneSpec:
    """One scene by suite name and index; an index out of range names the valid range.

    Copies and annotates that scene only: an episode loads its scene once per world, and copying
    the whole suite for it cost about 0.3 s (120 scenes)."""
    path, folder = _suite_path(suite, scenes_dir)
    scenes = _load_suite_cached(str(path), suite)
    if not 0 <= int(index) < len(scenes):
        raise InputError(f"scene index {index} out of range for suite {suite!r}; choose 0..{len(scenes) - 1}")
    return _own_copy(scenes[int(index)], folder)
