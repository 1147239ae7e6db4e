"""POMDP with hallucination (paper §5.2): the POMDP planner on a model in which every hypothesis
may hide an object (the belief's ``hidden_prob``), so moving an occluder to look behind it has
value. The step core estimates the belief with hallucination on for this method."""

from __future__ import annotations

from objcomp_replay.methods.pomdp import PomdpPlanner


class PomdpHallucination(PomdpPlanner):
    name = "pomdp-hallucination"
    hallucinates = True
    colour = (196, 78, 82)
    order = 3.0


METHOD = PomdpHallucination()
