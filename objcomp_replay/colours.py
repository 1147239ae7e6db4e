"""One colour per method for every figure and viewer panel, so a method is recognised by colour
in the comparison plots, the notebook and the Rerun recordings alike (RGB 0-255)."""

from __future__ import annotations

METHOD_COLOURS: dict[str, tuple[int, int, int]] = {
    "best-segmentation": (140, 140, 140), "max-utility": (76, 114, 176),
    "pomdp": (221, 132, 82), "pomdp-hallucination": (196, 78, 82)}
OTHER_METHOD_COLOUR = (60, 160, 90)


def method_colour(method: str) -> tuple[int, int, int]:
    return METHOD_COLOURS.get(method, OTHER_METHOD_COLOUR)


def method_hex(method: str) -> str:
    """The method's colour as "#rrggbb" (matplotlib)."""
    return "#{:02x}{:02x}{:02x}".format(*method_colour(method))
