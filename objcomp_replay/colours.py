"""Colours that mean the same thing in every figure and viewer panel (RGB 0-255): one per method
(each method declares its own, ``objcomp_replay.methods``), so a method is recognised by colour in
the comparison plots, the notebook and the Rerun recordings alike; and one per object that does not
change between compositions."""

from __future__ import annotations

import numpy as np


def method_colour(method: str) -> tuple[int, int, int]:
    """The colour the method declares (``Method.colour``); InputError for an unknown name."""
    from objcomp_replay.methods import get  # lazily: colours is a leaf the viewers import early

    r, g, b = get(method).colour
    return int(r), int(g), int(b)


def method_hex(method: str) -> str:
    """The method's colour as "#rrggbb" (matplotlib)."""
    return "#{:02x}{:02x}{:02x}".format(*method_colour(method))


def stable_object_ids(object_of_patch: np.ndarray) -> np.ndarray:
    """Per patch, the lowest patch index of its object in one composition.

    ``Belief.labels`` numbers objects by first appearance, so object 2 of one composition is
    another object in the next one when an earlier object splits; colouring objects by their
    lowest patch instead keeps the same object in the same colour across compositions (and a
    single-patch object in its patch's colour).
    """
    labels = np.asarray(object_of_patch, dtype=np.int64).reshape(-1)
    if labels.size == 0:
        return labels
    first = np.full(int(labels.max()) + 1, labels.size, np.int64)
    np.minimum.at(first, labels, np.arange(labels.size))
    return first[labels]


def palette(n: int) -> np.ndarray:
    """``n`` distinct, stable RGB colours (golden-ratio hues), for patches and objects: the
    Rerun recordings and the notebook figures colour patch ``i`` with ``palette(n)[i]``."""
    from matplotlib.colors import hsv_to_rgb

    hsv = np.stack([(np.arange(n) * 0.618033988749895) % 1.0, np.full(n, 0.65), np.full(n, 0.95)],
                   axis=1)
    return np.rint(hsv_to_rgb(hsv) * 255).astype(np.uint8).reshape(n, 3)
