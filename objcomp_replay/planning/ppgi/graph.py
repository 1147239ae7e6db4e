"""The policy graph PPGI plans: its nodes, the view an agent walks along, and a plan's statistics.

A layered policy graph has ``horizon`` layers, the first holding only the root, the others at most
``width`` nodes; each node has one action and an out-edge per observation into the next layer.
Graphs are immutable values: the solver builds new ones, ``advance`` walks them without copies,
and a graph advanced along the real observation is the next plan's warm start.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping
from dataclasses import dataclass, field

from objcomp_replay.errors import InputError

__all__ = ["PlanStats", "PolicyGraph", "PolicyNode"]


@dataclass(frozen=True)
class PolicyNode:
    """One node of a layered policy graph.

    ``edges`` maps observations sampled during planning to node indices of the next layer;
    ``default`` is the next node for every other observation. ``value`` and ``action_values`` are
    the backward-pass Monte Carlo estimates (per unit of belief mass at this node) of the chosen
    action and of every action; both are empty/NaN for nodes no backward pass has touched yet.
    """

    action: Hashable
    edges: Mapping[Hashable, int] = field(default_factory=dict)
    default: int = 0
    value: float = math.nan
    action_values: Mapping[Hashable, float] = field(default_factory=dict)


@dataclass(frozen=True)
class PlanStats:
    """How one ``plan`` call went: enough to judge convergence and to log timings."""

    iterations: int  # improvement passes completed (a replay re-runs exactly this many)
    improvements: int  # completed passes whose graph was kept
    elapsed_s: float
    stopped_by_budget: bool  # the time budget ended the improvement loop
    particle_steps: int  # model steps simulated, the cut-short pass included
    value_history: tuple[float, ...]  # best value estimate after the initial graph and each pass
    warm_started: bool
    cut_pass_steps: int = 0  # of particle_steps, those of a pass the budget cut short (discarded)
    layers_completed: int = 0  # backward layers done: horizon per completed pass + those of a cut one
    cut_pass_layers: int = 0  # backward layers the cut pass had finished when the budget ended it
    pass_share: float = 1.0  # share of each node's particles the passes used (< 1: sized to fit)
    setup_complete: bool = True  # the initial evaluation and the root's valuation finished
    final_evaluated: bool = True  # the value is a fresh estimate (False: the kept graph's last one)
    eval_repeats: int = 0  # forward passes per value estimate (0: none ran)
    model_calls: int = 0

    @property
    def passes(self) -> int:
        """Improvement passes completed (``iterations``)."""
        return self.iterations


class PolicyGraph:
    """A position in a layered policy graph: the node the agent is at, and the graph below it.

    Graphs are immutable; ``advance`` returns a new view sharing the same layers, so the policy of a
    whole episode segment costs no copies. ``value`` at the root is a fresh forward-pass estimate
    (mean of ``PPGI.EVAL_REPEATS`` passes, on streams no acceptance test used) of following the graph
    from the planning belief; after ``advance`` it is the backward-pass estimate of the node reached
    (conditioned on the belief the planner predicted for that node, not on the real one).
    """

    def __init__(self, layers: tuple[tuple[PolicyNode, ...], ...], layer: int = 0, node: int = 0,
                 root_value: float | None = None, root_action_values: Mapping[Hashable, float] | None = None,
                 stats: PlanStats | None = None) -> None:
        self._layers = layers
        self._layer = layer
        self._node = node
        self._root_value = root_value
        self._root_action_values = dict(root_action_values) if root_action_values is not None else None
        self.stats = stats

    @property
    def node(self) -> PolicyNode:
        return self._layers[self._layer][self._node]

    @property
    def action(self) -> Hashable:
        """The action to execute now."""
        return self.node.action

    @property
    def value(self) -> float:
        """Estimated expected (discounted) reward of following the graph from here."""
        if self._root_value is not None:
            return self._root_value
        return self.node.value

    @property
    def action_values(self) -> dict[Hashable, float]:
        """Monte Carlo value of every action at this node, from the last backward pass.

        The value of action ``a`` is its expected immediate reward plus the value of the best
        continuation into the graph's next layer, so a replay can show how close the runners-up were.
        Each is a maximum over noisy estimates, hence a little optimistic compared with ``value``.
        """
        if self._root_action_values is not None:
            return dict(self._root_action_values)
        return dict(self.node.action_values)

    @property
    def layers(self) -> tuple[tuple[PolicyNode, ...], ...]:
        """All layers of the underlying graph (layer 0 is the root of the plan)."""
        return self._layers

    @property
    def position(self) -> tuple[int, int]:
        """(layer, node) of this view in ``layers``."""
        return self._layer, self._node

    @property
    def steps_left(self) -> int:
        """Number of actions this graph still prescribes, this one included."""
        return len(self._layers) - self._layer

    @property
    def observations(self) -> tuple[Hashable, ...]:
        """Observations with an explicit out-edge at this node."""
        return tuple(self.node.edges)

    def advance(self, observation: Hashable, use_default: bool = False) -> PolicyGraph | None:
        """Follow the out-edge of a real observation.

        Returns ``None`` when the graph ends here, or when the observation was never sampled during
        planning and ``use_default`` is false: the planner's belief did not foresee it, so the caller
        should re-plan from its own updated belief. With ``use_default=True`` an unseen observation
        follows the node's default edge (the node best for this node's predicted belief as a whole).
        """
        if self._layer + 1 >= len(self._layers):
            return None
        node = self.node
        try:
            target = node.edges.get(observation)
        except TypeError as exc:
            raise InputError(f"observation {observation!r} is not hashable") from exc
        if target is None:
            if not use_default:
                return None
            target = node.default
        return PolicyGraph(self._layers, self._layer + 1, int(target))

    def __repr__(self) -> str:
        return (f"PolicyGraph(action={self.action!r}, value={self.value:.4g}, "
                f"layer={self._layer}/{len(self._layers)})")
