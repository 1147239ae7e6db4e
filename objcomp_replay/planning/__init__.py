"""Planning stage: the generic solver(s) apart from the problem they solve.

- ``planning.ppgi``: PPGI, the point-based policy-graph solver; knows nothing of manipulation.
- ``planning.problems``: small benchmark POMDPs (tiger, rocksample) for the solver.
- ``planning.manipulation``: the manipulation problem (grasps, quality, success, action set,
  greedy values, the manipulation POMDP). The decision methods built on it are
  ``objcomp_replay.methods``.

Each name has one home: import from the subpackage that owns it (see docs/architecture.md).
"""
