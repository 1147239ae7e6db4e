"""Printed-packaging textures for the household objects of the training-only suite.

Real household boxes and cans are printed: labels, stripes, logos, so one object breaks into many
colour patches whose centroids lie far apart. Flat-coloured sim objects give one patch per face,
and a pair model trained on them learns "far apart means another object". Painting a seeded
random texture (colour blocks, stripes, blobs) onto the big objects of a training scene gives the
model same-object pairs across labels and faces. Applied after the world is built, only by
training code (``objcomp_replay.perception.training``): published suites render unchanged.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
import pybullet as p

TEXTURE_PX = 128


def packaging_texture(rng: np.random.Generator, size: int = TEXTURE_PX) -> np.ndarray:
    """(size, size, 3) uint8 RGB: a base colour with 2-5 printed blocks, stripes or discs."""
    img = np.empty((size, size, 3), np.uint8)
    img[:] = rng.integers(30, 235, size=3)
    for _ in range(int(rng.integers(2, 6))):
        colour = tuple(int(c) for c in rng.integers(0, 256, size=3))
        shape = rng.integers(0, 3)
        if shape == 0:  # a label block
            x0, y0 = rng.integers(0, size - 16, size=2)
            w, h = rng.integers(16, size // 2, size=2)
            cv2.rectangle(img, (int(x0), int(y0)), (int(x0 + w), int(y0 + h)), colour, -1)
        elif shape == 1:  # a band across
            y0 = int(rng.integers(0, size - 8))
            img[y0:y0 + int(rng.integers(8, size // 3))] = colour
        else:  # a logo disc
            c = tuple(int(v) for v in rng.integers(16, size - 16, size=2))
            cv2.circle(img, c, int(rng.integers(8, size // 4)), colour, -1)
    return img


def is_household(info) -> bool:
    """Boxes and cylinders of household size (>= 5 cm): the ones that get printed."""
    spec = info.spec
    if spec is None:
        return False
    if spec.kind == "mesh":
        return spec.mesh.startswith(("box_", "bar_"))
    return spec.kind == "cylinder" and spec.radius >= 0.025


def apply_packaging_textures(world, rng: np.random.Generator) -> int:
    """Texture every household object of ``world``; returns how many were painted.

    pybullet loads textures from files only, so each image goes through a temporary PNG.
    """
    n = 0
    with tempfile.TemporaryDirectory() as tmp:
        for body, info in sorted(world.objects.items()):
            if not is_household(info):
                continue
            path = Path(tmp) / f"tex_{body}.png"
            cv2.imwrite(str(path), packaging_texture(rng)[:, :, ::-1])
            tex = p.loadTexture(str(path), physicsClientId=world.cid)
            p.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1],
                                physicsClientId=world.cid)
            n += 1
    return n
