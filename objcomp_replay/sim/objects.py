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


BOX_DENSITY = 250.0  # kg/m^3: a packed cardboard box
CUP_WALL = 0.004  # m, wall and bottom thickness of a cup
CUP_SEGMENTS = 12  # wall boxes around the rim (with the 4 of the bottom: pybullet's 16-shape limit)
CUP_MASS = 0.06  # kg


def build_box(spec: ObjectSpec, cid: int) -> int:
    half = [d / 2 for d in spec.dims]
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=COLORS[spec.color],
                              physicsClientId=cid)
    mass = BOX_DENSITY * float(np.prod(spec.dims))
    body = p.createMultiBody(baseMass=mass, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                             physicsClientId=cid)
    _set_friction(body, 0, cid)
    return body


def build_cup(spec: ObjectSpec, cid: int) -> int:
    """An open cylinder: a bottom and CUP_SEGMENTS wall boxes, one rigid base of many shapes.

    The body origin is the cup's centre (half height), like a cylinder's, so drops treat it alike.
    """
    r, h, w = spec.radius, spec.height, CUP_WALL
    seg_half = [w / 2, r * np.pi / CUP_SEGMENTS + w / 2, h / 2]
    angles = np.arange(CUP_SEGMENTS) * 2 * np.pi / CUP_SEGMENTS
    # the bottom: four squares turned by 22.5 degrees cover the disc up to a 16-gon (boxes only:
    # pybullet's visual shape arrays crash on cylinders)
    bottom = [0.0, np.pi / 8, np.pi / 4, 3 * np.pi / 8]
    side = (r - w) / np.cos(np.pi / 8) * np.cos(np.pi / 4) * 1.08
    halves = [[side, side, w / 2]] * len(bottom) + [seg_half] * CUP_SEGMENTS
    pos = ([[0.0, 0.0, -h / 2 + w / 2]] * len(bottom)
           + [[(r - w / 2) * np.cos(a), (r - w / 2) * np.sin(a), 0.0] for a in angles])
    orn = [p.getQuaternionFromEuler([0, 0, float(a)]) for a in (*bottom, *angles)]
    types = [p.GEOM_BOX] * len(halves)
    halves = [[float(v) for v in x] for x in halves]  # pybullet's array calls want plain floats
    pos = [[float(v) for v in x] for x in pos]
    orn = [[float(v) for v in x] for x in orn]
    col = p.createCollisionShapeArray(types, halfExtents=halves, collisionFramePositions=pos,
                                      collisionFrameOrientations=orn, physicsClientId=cid)
    vis = p.createVisualShapeArray(types, halfExtents=halves, visualFramePositions=pos,
                                   visualFrameOrientations=orn,
                                   rgbaColors=[list(COLORS[spec.color])] * len(types),
                                   physicsClientId=cid)
    body = p.createMultiBody(baseMass=CUP_MASS, baseCollisionShapeIndex=col,
                             baseVisualShapeIndex=vis, physicsClientId=cid)
    _set_friction(body, 0, cid)
    return body


def print_texture(body: int, seed: int, cid: int) -> None:
    """A printed-packaging texture (household_textures) drawn from ``seed`` on the body."""
    import tempfile
    from pathlib import Path

    import cv2

    from objcomp_replay.sim.household_textures import packaging_texture

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tex.png"
        cv2.imwrite(str(path), packaging_texture(np.random.default_rng(seed))[:, :, ::-1])
        tex = p.loadTexture(str(path), physicsClientId=cid)
    p.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=cid)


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
    elif spec.kind == "box":
        body = build_box(spec, cid)
    elif spec.kind == "cup":
        body = build_cup(spec, cid)
    else:
        body = build_mesh(spec, cid)
    if spec.texture_seed >= 0:
        print_texture(body, spec.texture_seed, cid)
    colors = spec.part_colors
    return ObjectInfo(body_id=body, name=spec.name, kind=spec.kind, part_colors=colors,
                      fully_red=spec.fully_red, n_parts=len(colors), spec=spec)
