"""Which objects the camera sees in a settled scene: each object's visible share of its own pixels.

An object is *hidden* when fewer than HIDDEN_VISIBLE_SHARE of the pixels it covers when rendered
alone (every other object moved away, table and boxes kept) are visible in the scene's
segmentation mask. The suites record this for the initial view so that "does the scene hide a
fully red object" is a property of the scene, measured once by the generator, and hallucination
can be scored against it (benchmarks/hallucination_eval.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from objcomp_replay.sim.world import FLOOR_Z, SimWorld

#: the issue's definition: under 10 % of the pixels an object shows alone are visible
HIDDEN_VISIBLE_SHARE = 0.10


@dataclass(frozen=True)
class ObjectVisibility:
    body_id: int
    name: str
    fully_red: bool
    visible_px: int  # pixels of the object in the scene's segmentation mask
    alone_px: int  # pixels it covers rendered alone from the same pose

    @property
    def visible_share(self) -> float:
        return self.visible_px / self.alone_px if self.alone_px else 0.0

    @property
    def hidden(self) -> bool:
        return self.visible_share < HIDDEN_VISIBLE_SHARE


def object_masks_alone(world: SimWorld, bodies: list[int] | None = None) -> dict[int, np.ndarray]:
    """(H, W) bool mask of each of ``bodies`` (default: every object) rendered alone in its current
    pose; the world is put back exactly (``restore_snapshot``) afterwards."""
    state = world.snapshot()
    ids = world.object_ids
    masks: dict[int, np.ndarray] = {}
    try:
        for b in (ids if bodies is None else bodies):
            for k, other in enumerate(ids):
                if other != b:  # parked below the floor, out of the camera's view
                    p.resetBasePositionAndOrientation(other, [2.0 + 0.3 * k, 2.0, FLOOR_Z - 1.0],
                                                      [0, 0, 0, 1], physicsClientId=world.cid)
            masks[b] = np.asarray(world.render(noise=False).gt_body == b)
            world.restore_snapshot(state)
    finally:
        world.restore_snapshot(state)
    return masks


def scene_visibility(world: SimWorld) -> list[ObjectVisibility]:
    """Visible and alone pixel counts of every object in the world's current state."""
    seen = world.render(noise=False).gt_body
    alone = object_masks_alone(world)
    out = []
    for b in world.object_ids:
        info = world.objects[b]
        out.append(ObjectVisibility(body_id=b, name=info.name, fully_red=info.fully_red,
                                    visible_px=int(np.count_nonzero(seen == b)),
                                    alone_px=int(np.count_nonzero(alone[b]))))
    return out


#: metres added on every side of an object's axis-aligned box before projecting it, and pixels
#: added on every side of the projected box: slack so that the box surely holds every pixel the
#: object covers rendered alone (objects are boxes and cylinders whose visual shape lies inside
#: their collision box; the margins cover the cylinder's tessellation and pixel rounding)
BOUND_MARGIN_M = 0.01
BOUND_MARGIN_PX = 2


def alone_px_bound(world: SimWorld, body: int) -> int:
    """An upper bound on the pixels ``body`` covers rendered alone: the pixel box of its
    (widened) axis-aligned box's eight corners, projected with the camera's intrinsics; the whole
    image when a corner lies behind the near plane."""
    cam = world.camera
    lo, hi = world.body_aabb(body)
    lo, hi = lo - BOUND_MARGIN_M, hi + BOUND_MARGIN_M
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    in_cam = (np.linalg.inv(cam.T_world_camera()) @ corners.T)[:3]
    if np.any(in_cam[2] <= cam.near):
        return cam.width * cam.height
    uv = (cam.K @ in_cam)[:2] / in_cam[2]
    w = math.ceil(uv[0].max()) - math.floor(uv[0].min()) + 1 + 2 * BOUND_MARGIN_PX
    h = math.ceil(uv[1].max()) - math.floor(uv[1].min()) + 1 + 2 * BOUND_MARGIN_PX
    return min(cam.width * cam.height, w * h)


def hidden_masks(world: SimWorld) -> dict[int, np.ndarray]:
    """Each hidden object of the world's current state (``ObjectVisibility.hidden``) with its mask
    rendered alone, in object order: what ``scene_visibility`` then ``object_masks_alone`` of its
    hidden objects give, with fewer renders.

    Why: the model experiment needs only which objects are hidden and where they lie, and
    rendering every object alone (twice for the hidden ones) was a third of its time. An object
    whose visible pixels are at least HIDDEN_VISIBLE_SHARE of ``alone_px_bound`` cannot be hidden
    (its share is at least that), so it is not rendered alone; the others are, exactly as
    ``scene_visibility`` renders them, and the same rule decides.
    """
    seen = world.render(noise=False).gt_body
    visible = {b: int(np.count_nonzero(seen == b)) for b in world.object_ids}
    unsure = [b for b in world.object_ids
              if visible[b] <= HIDDEN_VISIBLE_SHARE * alone_px_bound(world, b)]
    masks = object_masks_alone(world, unsure)
    info = world.objects
    return {b: m for b, m in masks.items()
            if ObjectVisibility(body_id=b, name=info[b].name, fully_red=info[b].fully_red,
                                visible_px=visible[b], alone_px=int(np.count_nonzero(m))).hidden}


def visibility_annotation(vis: list[ObjectVisibility]) -> dict:
    """The JSON the suites store per scene (object names, shares rounded to 3 digits)."""
    hidden = [v.name for v in vis if v.hidden]
    return {"visible_share": {v.name: round(v.visible_share, 3) for v in vis},
            "hidden": hidden,
            "hidden_fully_red": [v.name for v in vis if v.hidden and v.fully_red],
            "hidden_rule": f"visible share of the pixels shown alone < {HIDDEN_VISIBLE_SHARE}"}


#: a hidden object lies "behind" a hypothesis when at least this share of the pixels it shows
#: alone falls on the hypothesis's patches in the scene (the occluder covers that much of it)
HIDDEN_BEHIND_SHARE = 0.3


def hidden_behind(patch_labels: np.ndarray, hypotheses: list[tuple[int, ...]],
                  masks: dict[int, np.ndarray]) -> dict[int, list[int]]:
    """Hypothesis index -> the hidden objects (keys of ``masks``, each an object's mask alone)
    that lie behind it (HIDDEN_BEHIND_SHARE of their own pixels on its patches)."""
    labels = np.asarray(patch_labels)
    n = int(labels.max()) + 1 if labels.size and labels.max() >= 0 else 0
    out: dict[int, list[int]] = {}
    for body, mask in masks.items():
        total = int(mask.sum())
        if total == 0 or n == 0:
            continue
        under = labels[mask]
        counts = np.bincount(under[under >= 0], minlength=n)
        for k, h in enumerate(hypotheses):
            if counts[list(h)].sum() >= HIDDEN_BEHIND_SHARE * total:
                out.setdefault(k, []).append(body)
    return out
