"""Immediate values of grasps, and the greedy choice among them (the paper's baselines, §6).

Best segmentation and Maximum utility both value each grasp and destination by its expected
immediate reward only, and differ in the compositions they average over; both choose through
``greedy_choice``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from objcomp_replay.planning.manipulation.hypotheses import HypothesisTable
from objcomp_replay.planning.manipulation.pomdp_model import task_destinations
from objcomp_replay.types import Action


def immediate_values(table: HypothesisTable, success: np.ndarray, grasps: Sequence[int], task: str,
                     weights: np.ndarray, *, observed_red: bool = False) -> np.ndarray:
    """(len(grasps), n_destinations) expected immediate reward of each grasp and destination.

    Per composition the grasp acts on its object with the highest success probability (as in the
    POMDP's dynamics). Search's red box pays +1 for a fully red object and -1 otherwise, so its
    expectation is p_success (2 P(red) - 1); with ``observed_red`` the object is taken to be red
    as observed (best-segmentation acts on its observation as if it were the truth).
    """
    dests = task_destinations(task)
    out = np.zeros((len(grasps), len(dests)))
    member = table.membership
    rows = np.arange(member.shape[0])
    for i, k in enumerate(grasps):
        m = success[k][None, :] * member
        j = np.argmax(m, axis=1)
        p = m[rows, j]
        for d, dest in enumerate(dests):
            if dest == "off_table":
                v = p
            elif dest == "red_box":
                v = p if observed_red else p * (2.0 * table.p_red[j] - 1.0)
            else:
                v = np.zeros_like(p)
            out[i, d] = float(np.dot(weights, v))
    return out


def greedy_choice(table: HypothesisTable, success: np.ndarray, task: str, weights: np.ndarray,
                  grasps: list[int], observed_red: bool) -> tuple[list[Action], np.ndarray, int]:
    """Stop and every (grasp, destination) with its immediate value; the index of the best.

    Stop (index 0, value 0) wins ties and every value <= 1e-12: no expected gain, no move. With
    ``observed_red`` the green box is not offered (only observed-red objects are moved, into the
    red box).
    """
    dests = task_destinations(task)
    vals = immediate_values(table, success, grasps, task, weights, observed_red=observed_red)
    candidates = [Action.stop()]
    values = [0.0]
    for i, k in enumerate(grasps):
        for d, dest in enumerate(dests):
            if observed_red and dest == "green_box":
                continue  # best-segmentation only puts observed-red objects in the red box
            candidates.append(Action("grasp", int(k), dest))
            values.append(float(vals[i, d]))
    values_arr = np.array(values)
    chosen = int(np.argmax(values_arr))  # stop (index 0) wins ties: no expected gain, no move
    if values_arr[chosen] <= 1e-12:
        chosen = 0
    return candidates, values_arr, chosen
