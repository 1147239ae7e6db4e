"""The one small protocol every decision method implements, and the data it decides on.

A method is an object with a ``name``, whether it ``hallucinates`` (decides on a belief with
hidden-object probabilities, which the step core then estimates for it), a ``colour`` (figures,
notebook, Rerun), an ``order`` (its place in the paper's order, simplest first: the one-sided
tests' hypothesis is that a method later in the order earns more) and two decisions:

- ``decide(inputs)``: the live protocol; a choice among candidate actions on a belief, from the
  tables ``methods.decide`` builds once for every method (``DecisionInputs``);
- ``choose(model, particles, config, rng, seed)``: the model protocol of ``reproduce
  --experiment search-model``; an action on a particle belief of the manipulation POMDP.

Both must be pure functions of their inputs and seed: ``verify`` re-runs ``decide`` on recorded
inputs and demands the identical decision.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.hypotheses import HypothesisTable
from objcomp_replay.planning.manipulation.pomdp_model import ManipulationPOMDP
from objcomp_replay.types import Action, Belief, GraspRecord, Percept


@dataclass(frozen=True)
class SolverReplay:
    """What a budgeted plan recorded of its solver (``decision.info``), so that a replay re-runs
    exactly those passes without a clock: the passes completed, the share of particles they used
    and the forward passes per value estimate (``PlanStats``; ``PPGI.fixed``)."""

    iterations: int
    pass_share: float = 1.0
    eval_repeats: int | None = None

    @classmethod
    def from_info(cls, info: dict[str, Any]) -> SolverReplay | None:
        """From a recorded decision's info; None when it records no solver passes. Recordings made
        before the share and repeats were recorded replay as before (whole passes, default repeats)."""
        if info.get("iterations") is None:
            return None
        repeats = info.get("eval_repeats")
        return cls(int(info["iterations"]), float(info.get("pass_share", 1.0)),
                   None if repeats is None else int(repeats))


@dataclass
class DecisionInputs:
    """What every method decides on at one step (built once by ``methods.decide``).

    ``info`` and ``timings`` are the decision's own dicts: a method adds its entries to them
    (they are recorded, so their keys are part of what ``verify`` compares).
    """

    belief: Belief
    percept: Percept
    history: Sequence[GraspRecord]
    task: str
    config: PlannerConfig
    seed: int
    solver_replay: SolverReplay | None  # a replay of a budgeted plan: its recorded passes (None: the config's)
    table: HypothesisTable
    success: np.ndarray  # (H, H) table.root_success()
    graspable: list[int]  # hypotheses whose grasp can succeed on something
    info: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Choice:
    """A method's answer: every candidate it valued, their values, the index of the chosen one."""

    candidates: list[Action]
    values: np.ndarray
    chosen: int


@runtime_checkable
class Method(Protocol):
    """A decision method (see the module docstring)."""

    name: str
    hallucinates: bool
    colour: tuple[int, int, int]
    order: float

    def decide(self, inputs: DecisionInputs) -> Choice:
        """The action to take now on the belief in ``inputs``."""
        ...

    def choose(self, model: ManipulationPOMDP, particles: list[bytes], config: PlannerConfig,
               rng: np.random.Generator, seed: int) -> Action:
        """The action to take now on a particle belief of ``model`` (the model protocol)."""
        ...
