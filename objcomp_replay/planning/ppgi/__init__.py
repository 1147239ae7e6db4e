"""PPGI, the generic online POMDP solver: ``from objcomp_replay.planning.ppgi import PPGI``.

``graph`` holds the policy graph (what a plan is), ``simulator`` the model seen as array steps,
``solver`` the improvement passes, ``settings`` the planner's settings and their defaults. Nothing here knows about manipulation.
"""

from objcomp_replay.planning.ppgi.graph import PlanStats, PolicyGraph, PolicyNode
from objcomp_replay.planning.ppgi.settings import PPGISettings
from objcomp_replay.planning.ppgi.solver import PPGI, GenerativeModel

__all__ = ["PPGI", "GenerativeModel", "PPGISettings", "PlanStats", "PolicyGraph", "PolicyNode"]
