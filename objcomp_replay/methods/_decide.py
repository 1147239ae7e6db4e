"""``decide``: one decision step of any method, on a belief and the percept it came from.

Everything the methods share is done here once (validation, the hypothesis table, the success
of every grasp on every hypothesis, which grasps can succeed at all), then the method named is
resolved in the registry and chooses; the ``Decision`` is assembled here so candidates, values and
``hypothesis_grasps`` are filled the same way for every method. ``decide`` is a pure function of
its inputs and seed: the replay re-runs it on recorded inputs and must obtain the identical
decision (timings aside).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.methods._base import DecisionInputs, SolverReplay
from objcomp_replay.methods._registry import get
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.hypotheses import (HypothesisTable, build_hypothesis_table,
                                                             same_table_beliefs)
from objcomp_replay.planning.manipulation.pomdp_model import task_destinations
from objcomp_replay.types import Action, Belief, Decision, GraspRecord, Percept


def _decision(method: str, table: HypothesisTable, candidates: list[Action], values: np.ndarray,
              chosen: int, seed: int, timings: dict[str, float], info: dict[str, Any]) -> Decision:
    action = candidates[chosen]
    grasp = None
    if action.kind == "grasp":
        g = table.geometry[action.target]
        grasp = g.grasp if g is not None else None
    # the grasp of every hypothesis the method valued, so recordings can show them all in 3D
    targets = sorted({a.target for a in candidates if a.kind == "grasp"})
    grasps = {k: geo.grasp for k in targets
              if 0 <= k < len(table.geometry) and (geo := table.geometry[k]) is not None}
    return Decision(method=method, action=action, value=float(values[chosen]),
                    candidates=candidates, values=np.asarray(values, dtype=np.float64),
                    stop=action.kind == "stop", grasp=grasp, timings=timings, seed=int(seed),
                    info=info, hypothesis_grasps=grasps)


@dataclass
class SharedTables:
    """Hypothesis tables built once for every method that decides on the same inputs at a step.

    Why: a counterfactual step decides with every method on one recorded belief, and each
    decision built the same table again (about 0.05 s per decision on a search scene). The table
    is a function of the percept, belief, history and planner settings, and no method writes to
    it, so the methods share it; percept and history are matched by identity (the very objects),
    the settings by equality, the belief by what the builder reads of it
    (``same_table_beliefs``: a hallucinating method's belief shares the plain one's table).
    """

    _built: list[tuple[Percept, Belief, Sequence[GraspRecord], PlannerConfig, HypothesisTable]] = \
        field(default_factory=list)

    def table(self, percept: Percept, belief: Belief, history: Sequence[GraspRecord],
              config: PlannerConfig) -> HypothesisTable:
        for p, b, h, c, t in self._built:
            if p is percept and h is history and c == config and same_table_beliefs(b, belief):
                return t
        table = build_hypothesis_table(percept, belief, history, config)
        self._built.append((percept, belief, history, config, table))
        return table


def decide(method: str, belief: Belief, percept: Percept, history: Sequence[GraspRecord],
           task: str, *, config: PlannerConfig = PlannerConfig(), seed: int = 0,
           solver_replay: SolverReplay | None = None, shared: SharedTables | None = None
           ) -> Decision:
    """Choose the next action with the method called ``method`` (``methods.names()``).

    With ``config.time_budget_s`` set, the POMDP methods plan until the clock says stop and record
    the improvement passes that completed in ``info["iterations"]``, with their share of particles
    and value repeats; a replay passes them back as ``solver_replay``
    (``SolverReplay.from_info(info)``) to re-run exactly those passes without a clock, bit for bit
    also when the passes were sized to fit the budget. ``shared``: tables built by an earlier
    decision on the same inputs are used again (``SharedTables``).
    """
    chooser = get(method)
    task_destinations(task)
    if not isinstance(config, PlannerConfig):
        raise InputError(f"config must be a PlannerConfig, got {type(config).__name__}")
    if len(belief.weights) != belief.labels.shape[0] or len(belief.composition_hypotheses) != len(belief.weights):
        raise InputError(f"belief has {belief.labels.shape[0]} compositions but "
                         f"{len(belief.weights)} weights / {len(belief.composition_hypotheses)} member lists")
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    table = (shared.table(percept, belief, history, config) if shared is not None
             else build_hypothesis_table(percept, belief, history, config))
    if table.n_hypotheses == 0 or table.weights.size == 0:  # nothing on the table to act on
        timings["total"] = time.perf_counter() - t0
        return _decision(method, table, [Action.stop()], np.zeros(1), 0, seed, timings,
                         {"n_hypotheses": table.n_hypotheses, "n_compositions": int(table.weights.size)})
    success = table.root_success()
    timings["tables"] = time.perf_counter() - t0
    info: dict[str, Any] = {"n_hypotheses": table.n_hypotheses, "n_compositions": int(table.weights.size)}
    graspable = [k for k in range(table.n_hypotheses) if success[k].max() > 0]
    inputs = DecisionInputs(belief=belief, percept=percept, history=history, task=task,
                            config=config, seed=int(seed), solver_replay=solver_replay,
                            table=table, success=success, graspable=graspable, info=info,
                            timings=timings)
    choice = chooser.decide(inputs)
    n = len(choice.candidates)
    values = np.asarray(choice.values, dtype=np.float64)
    if n == 0 or values.shape != (n,) or not 0 <= int(choice.chosen) < n:
        raise InputError(f"method {method!r} returned {n} candidate(s), values of shape "
                         f"{values.shape} and choice {choice.chosen}")
    timings["total"] = time.perf_counter() - t0
    return _decision(method, table, list(choice.candidates), values, int(choice.chosen), seed,
                     timings, info)
