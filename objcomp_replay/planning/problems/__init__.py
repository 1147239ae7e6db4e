"""Classic POMDPs with known answers, as generic models for testing and benchmarking the solver.

They implement the solver protocol of ``objcomp_replay.planning.ppgi`` (``actions``, ``step`` and a
vectorised ``step_batch`` that draws the same random numbers as repeated ``step`` calls, so a
planner gives bit-identical results with either). RockSample also has the array protocol
(``step_array`` with per-particle actions, one uniform per particle in array order).
"""

from objcomp_replay.planning.problems.rocksample import RockSample, RockSampleConfig, RockSampleExitLeaf, RockSampleMDPLeaf
from objcomp_replay.planning.problems.tiger import Tiger, TigerConfig

__all__ = ["Tiger", "TigerConfig", "RockSample", "RockSampleConfig", "RockSampleExitLeaf",
           "RockSampleMDPLeaf"]
