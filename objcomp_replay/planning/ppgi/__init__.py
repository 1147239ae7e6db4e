"""PPGI, the generic online POMDP solver: ``from objcomp_replay.planning.ppgi import PPGI``.

``graph`` holds the policy graph (what a plan is), ``simulator`` the model seen as array steps,
``solver`` the improvement passes. Nothing here knows about manipulation.
"""

from objcomp_replay.planning.ppgi.graph import PlanStats, PolicyGraph, PolicyNode
from objcomp_replay.planning.ppgi.solver import PPGI, GenerativeModel

__all__ = ["PPGI", "GenerativeModel", "PlanStats", "PolicyGraph", "PolicyNode"]
