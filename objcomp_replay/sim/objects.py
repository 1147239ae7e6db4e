"""Build scene objects as pybullet bodies and describe them with ground truth (ObjectInfo).

Composites are one multi-body whose bricks are links on fixed joints: one body id (the object) and
one link index per brick (the part), which is exactly the ground truth segmentation needs — a
single-link body coloured with ``rgbaColors`` would settle faster but lose the part ids.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p
import pybullet_data

from objcomp_replay.sim.scene_spec import BRICK_HEIGHT, BRICK_SIZES, COLORS, MESHES, ObjectSpec

BRICK_MASS = 0.02  # kg per brick (a Duplo 2x1 weighs a few grams; heavier settles more calmly)
CYLINDER_DENSITY = 500.0  # kg/m^3, wood-like
LATERAL_FRICTION = 0.9
ROLLING_FRICTION = 0.002  # below ~1e-3 cylinders roll off forever (docs/field-notes.md)
SPINNING_FRICTION = 0.002


@dataclass
class ObjectInfo:
    """Ground truth of one object: what evaluation and training need, by body id."""

    body_id: int
    name: str
    kind: str
    part_colors: list[str]
    fully_red: bool
    n_parts: int
    spec: ObjectSpec | None = None


def _brick_extents(size: str, rotated: bool) -> np.ndarray:
    length, width = BRICK_SIZES[size]
    if rotated:
        length, width = width, length
    return np.array([length / 2, width / 2, BRICK_HEIGHT / 2])


def _set_friction(body: int, n_links: int, cid: int) -> None:
    for link in range(-1, n_links):
        p.changeDynamics(body, link, lateralFriction=LATERAL_FRICTION, rollingFriction=ROLLING_FRICTION,
                         spinningFriction=SPINNING_FRICTION, physicsClientId=cid)


def build_bricks(spec: ObjectSpec, cid: int) -> int:
    """A brick or a composite: the first brick is the base, the others fixed links (part = link + 1)."""
    offsets = np.array([part.offset for part in spec.parts], dtype=np.float64)
    centre = offsets.mean(axis=0)  # so the body origin sits near the object's middle
    shapes = []
    for part in spec.parts:
        half = _brick_extents(part.size, part.rotated).tolist()
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=COLORS[part.color],
                                  physicsClientId=cid)
        shapes.append((col, vis))
    base_col, base_vis = shapes[0]
    n = len(spec.parts)
    rel = offsets - centre
    body = p.createMultiBody(
        baseMass=BRICK_MASS, baseCollisionShapeIndex=base_col, baseVisualShapeIndex=base_vis,
        basePosition=[0, 0, 0], baseInertialFramePosition=[0, 0, 0],
        linkMasses=[BRICK_MASS] * (n - 1),
        linkCollisionShapeIndices=[s[0] for s in shapes[1:]],
        linkVisualShapeIndices=[s[1] for s in shapes[1:]],
        linkPositions=[(rel[i] - rel[0]).tolist() for i in range(1, n)],
        linkOrientations=[[0, 0, 0, 1]] * (n - 1),
        linkInertialFramePositions=[[0, 0, 0]] * (n - 1),
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * (n - 1),
        linkParentIndices=[0] * (n - 1),
        linkJointTypes=[p.JOINT_FIXED] * (n - 1),
        linkJointAxis=[[0, 0, 1]] * (n - 1),
        physicsClientId=cid,
    )
    _set_friction(body, n - 1, cid)
    return body


def build_cylinder(spec: ObjectSpec, cid: int) -> int:
    col = p.createCollisionShape(p.GEOM_CYLINDER, radius=spec.radius, height=spec.height, physicsClientId=cid)
    vis = p.createVisualShape(p.GEOM_CYLINDER, radius=spec.radius, length=spec.height,
                              rgbaColor=COLORS[spec.color], physicsClientId=cid)
    mass = CYLINDER_DENSITY * np.pi * spec.radius**2 * spec.height
    body = p.createMultiBody(baseMass=float(mass), baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                             physicsClientId=cid)
    _set_friction(body, 0, cid)
    return body


def build_mesh(spec: ObjectSpec, cid: int) -> int:
    path, scale = MESHES[spec.mesh]
    body = p.loadURDF(f"{pybullet_data.getDataPath()}/{path}", globalScaling=scale, physicsClientId=cid)
    p.changeVisualShape(body, -1, rgbaColor=COLORS[spec.color], textureUniqueId=-1, physicsClientId=cid)
    p.changeDynamics(body, -1, mass=0.05, physicsClientId=cid)
    _set_friction(body, 0, cid)
    return body


def build_object(spec: ObjectSpec, cid: int) -> ObjectInfo:
    """Create the body for ``spec`` at the origin (the caller drops it) and describe it."""
    if spec.kind in ("brick", "composite"):
        body = build_bricks(spec, cid)
    elif spec.kind == "cylinder":
        body = build_cylinder(spec, cid)
    else:
        body = build_mesh(spec, cid)
    colors = spec.part_colors
    return ObjectInfo(body_id=body, name=spec.name, kind=spec.kind, part_colors=colors,
                      fully_red=spec.fully_red, n_parts=len(colors), spec=spec)
