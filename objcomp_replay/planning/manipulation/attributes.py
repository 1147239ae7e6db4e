"""The colour attribute: P(a hypothesis is fully red) and how reliably the robot reads it.

"Fully red" needs every part of the object red, visible or not: the visible patches' colour
probabilities multiply, and the occluded fraction of the hypothesis contributes a prior for the
unseen part, ``hidden_part_red ** occlusion`` (1 when nothing is hidden). The reading accuracy is
the paper's two colour-observation parameters (−0.5, −0.02) in the form docs/method-notes.md fits to them:
P(correct | v) = 1 − 0.5·exp(a + b·v), v the visible percentage (0.70 hidden, 0.96 fully visible).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from objcomp_replay.errors import InputError


@dataclass(frozen=True)
class AttributeParams:
    """Parameters of the colour attribute and its observation."""

    obs_a: float = -0.5  # the paper's first colour observation parameter
    obs_b: float = -0.02  # the paper's second, per visible percent
    hidden_part_red: float = 0.7  # P(an unseen part of a red-looking object is red too)
    observed_red_threshold: float = 0.5  # P(fully red) above which a hypothesis "is observed red"
    max_readings: int = 3  # colour readings per move: the objects most uncovered by it
    revealed_occlusion: float = 0.5  # occlusion assumed for a just-revealed hidden object

    def __post_init__(self) -> None:
        if not 0.0 <= self.hidden_part_red <= 1.0:
            raise InputError("AttributeParams.hidden_part_red must be in [0, 1]")
        if self.max_readings < 0:
            raise InputError("AttributeParams.max_readings must be non-negative")


def reading_accuracy(occlusion: float | np.ndarray, params: AttributeParams = AttributeParams()
                     ) -> float | np.ndarray:
    """P(the colour reading of an object is correct) given its occlusion in [0, 1]."""
    visible_pct = 100.0 * (1.0 - np.clip(np.asarray(occlusion, dtype=np.float64), 0.0, 1.0))
    out = 1.0 - 0.5 * np.exp(params.obs_a + params.obs_b * visible_pct)
    return float(out) if out.ndim == 0 else out


def p_fully_red(patch_p_red: np.ndarray, occlusion: float,
                params: AttributeParams = AttributeParams()) -> float:
    """P(the hypothesis made of these patches is fully red)."""
    p = np.clip(np.asarray(patch_p_red, dtype=np.float64), 0.0, 1.0)
    occ = float(np.clip(occlusion, 0.0, 1.0))
    return float(np.prod(p) * params.hidden_part_red ** occ)
