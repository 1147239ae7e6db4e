"""The restricted action set (§5.1.1): a few hypothesis grasps that cover the belief well.

The POMDP's cost grows with the number of actions, so only up to ``max_size`` grasps are offered.
The paper's objective, sum_h P(success | h, A) P(h) with P(success | h, A) the best grasp in A for
h, is a coverage function (monotone, submodular), so greedy selection is the standard
approximation (within 1 - 1/e of the integer programme's optimum).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from objcomp_replay.errors import InputError


@dataclass
class ActionSetResult:
    """Chosen grasps (hypothesis indices, in order of selection) and how much they cover."""

    grasps: list[int]
    value: float  # sum_h max_{k in A} P(success | h, k) P(h)
    full_value: float  # the same with every grasp allowed
    gains: list[float]  # marginal gain of each chosen grasp

    @property
    def ratio(self) -> float:
        """Expected success of the restricted set relative to the full set (1 when both are 0)."""
        return 1.0 if self.full_value <= 0 else self.value / self.full_value


def expected_success(success: np.ndarray, prob: np.ndarray, chosen: list[int]) -> float:
    """sum_h max_{k in chosen} success[k, h] * prob[h]."""
    if not chosen:
        return 0.0
    return float((success[chosen].max(axis=0) * prob).sum())


def restrict_action_set(success: np.ndarray, hyp_prob: np.ndarray, max_size: int = 10
                        ) -> ActionSetResult:
    """Greedily add the grasp that raises the expected success most, up to ``max_size`` grasps.

    ``success[k, h]`` is P(grasp k succeeds on h); ``hyp_prob[h]`` is P(h is an object). Grasps that
    add nothing are not taken (the set can come out smaller); ties go to the lower index.
    """
    success = np.asarray(success, dtype=np.float64)
    prob = np.asarray(hyp_prob, dtype=np.float64)
    if success.ndim != 2 or success.shape[1] != prob.shape[0]:
        raise InputError(f"success matrix {success.shape} does not match {prob.shape[0]} hypotheses")
    if max_size < 1:
        raise InputError(f"action set size must be >= 1, got {max_size}")
    K = success.shape[0]
    best = np.zeros(prob.shape[0])
    chosen: list[int] = []
    gains: list[float] = []
    weighted = success * prob[None, :]
    for _ in range(min(max_size, K)):
        gain = np.maximum(weighted - (best * prob)[None, :], 0.0).sum(axis=1)
        gain[chosen] = -1.0
        k = int(np.argmax(gain))
        if gain[k] <= 1e-12:
            break
        chosen.append(k)
        gains.append(float(gain[k]))
        best = np.maximum(best, success[k])
    full = float((success.max(axis=0) * prob).sum()) if K else 0.0
    return ActionSetResult(grasps=chosen, value=expected_success(success, prob, chosen),
                           full_value=full, gains=gains)
