"""Largest hypothesis first: a heuristic baseline the paper did not compare, as a method plugin.

Take the most likely composition of the belief as the segmentation and grasp its largest object
hypothesis (largest top-down footprint, i.e. the most occupied cells of the grasp planner's
wrist-plane grid) that a grasp can succeed on. Clearing carries it off the table; search puts an
object observed red (P(fully red) above the planner's observed-red threshold) into the red box and
anything else into the green box, out of the way. It stops only when no graspable hypothesis is
left. Expected values are reported for every candidate (the immediate reward in that composition)
but play no part in the choice: size alone decides, which is what makes it a baseline.

The same rule runs on particles for ``reproduce --experiment search-model``: the particles' most
frequent composition, its hypotheses still on the table in most of those particles; an object
revealed behind a moved one is grasped once no hypothesis is left (it has no footprint).
"""

from __future__ import annotations

import numpy as np

from objcomp_replay.methods import Choice, DecisionInputs
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.greedy import immediate_values
from objcomp_replay.planning.manipulation.hypotheses import HypothesisTable
from objcomp_replay.planning.manipulation.pomdp_model import (GRASP_REVEALED, LOC_TABLE,
                                                              ManipulationPOMDP, task_destinations)
from objcomp_replay.types import Action


def footprint(table: HypothesisTable, k: int) -> int:
    """Occupied wrist-plane grid cells of hypothesis ``k`` (0 without geometry)."""
    geo = table.geometry[k]
    return 0 if geo is None else int(len(geo.footprint))


def largest(table: HypothesisTable, hypotheses: list[int]) -> int:
    """Position in ``hypotheses`` of the largest footprint (the first among equals)."""
    sizes = np.array([footprint(table, k) for k in hypotheses])
    return int(np.argmax(sizes))


def destination(task: str, observed_red: bool) -> str:
    """Clearing: off the table; search: the red box for an object observed red, else the green."""
    if task == "clearing":
        return "off_table"
    return "red_box" if observed_red else "green_box"


class LargestHypothesisFirst:
    name = "largest-hypothesis-first"
    hallucinates = False
    colour = (60, 160, 90)
    order = -1.0  # simpler than every method of the paper: the one-sided tests expect it to lose

    def decide(self, inputs: DecisionInputs) -> Choice:
        table, belief, task = inputs.table, inputs.belief, inputs.task
        c = belief.most_likely()
        members = {int(h) for h in belief.composition_hypotheses[c]}
        grasps = [k for k in inputs.graspable if k in members]
        inputs.info["composition"] = int(c)
        if not grasps:
            return Choice([Action.stop()], np.zeros(1), 0)
        thr = inputs.config.attributes().observed_red_threshold
        weights = np.zeros_like(table.weights)
        weights[c] = 1.0
        vals = immediate_values(table, inputs.success, grasps, task, weights)
        dests = task_destinations(task)
        candidates, values = [Action.stop()], [0.0]
        for i, k in enumerate(grasps):
            dest = destination(task, bool(table.p_red[k] > thr))
            candidates.append(Action("grasp", int(k), dest))
            values.append(float(vals[i, dests.index(dest)]))
        inputs.info["footprint_cells"] = footprint(table, grasps[largest(table, grasps)])
        return Choice(candidates, np.array(values), 1 + largest(table, grasps))

    def choose(self, model: ManipulationPOMDP, particles: list[bytes], config: PlannerConfig,
               rng: np.random.Generator, seed: int) -> Action:
        comps = np.array([model.state_array(s)[0] for s in particles])
        top = int(np.bincount(comps).argmax())
        views = [model.describe(s) for s, c in zip(particles, comps) if c == top]
        on_table = np.mean([v["loc"] == LOC_TABLE for v in views], axis=0) > 0.5
        red = np.mean([v["attr"] for v in views], axis=0) > config.attributes().observed_red_threshold
        left = [k for k in model.grasps if on_table[k] and model.table.membership[top, k]]
        if left:
            k = left[largest(model.table, left)]
            return Action("grasp", int(k), destination(model.task, bool(red[k])))
        # describe()'s "hidden" per hypothesis: -1 none, 0 hidden, 1 revealed, 2 moved
        # (pomdp_model.unpack_codes); only a revealed object can be grasped
        revealed = np.mean([v["hidden"] == 1 for v in views], axis=0) > 0.5
        if revealed.any():  # the first revealed object still on the table, by its reading
            h = int(np.flatnonzero(revealed)[0])
            hred = bool(np.mean([v["hidden_red"][h] for v in views]) > 0.5)
            grab = Action(GRASP_REVEALED, -1, destination(model.task, hred))
            if grab in model.actions():
                return grab
        return Action.stop()


METHOD = LargestHypothesisFirst()
