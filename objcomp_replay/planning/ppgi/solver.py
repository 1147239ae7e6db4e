"""Particle-based policy graph improvement (PPGI), a generic online POMDP solver.

The paper plans with PPGI (Pajarinen & Kyrki 2017) because its beliefs are weighted particles of
object compositions: no explicit transition or observation matrices exist, only a simulator. PPGI
keeps a finite-horizon policy as a *layered policy graph* (``graph.py``) and improves it by
alternating

* a **forward pass** that pushes the belief particles through the graph (every node collects the
  weighted particles that reach it) and estimates the graph's value, and
* a **backward pass** that, from the last layer to the root, re-chooses every node's action and,
  for every observation sampled after that action, the next-layer node whose sub-policy has the
  highest Monte Carlo value for the particles that made that observation.

A new graph replaces the best one only if its forward-pass value estimate is higher. Observations
may be high-dimensional (every state a different one), so only observations actually sampled get
an explicit edge; every node also has a *default edge* for any other observation.

Both passes are vectorised (``simulator.py``): a forward step moves all particles of all nodes of
a layer at once (one model call per distinct action); the backward pass of layer t steps every
node's particles under every action in one batch, rolls every surviving particle out through every
candidate next node in one batch per later layer, and chooses edges and actions with ``bincount``
and ``argmax`` over (node, action, observation, candidate) arrays. Python work per pass is
O(horizon**2) model calls, independent of the number of particles.

Choices this implementation makes where the method leaves freedom (each one measured on Tiger and
RockSample against exact optima, see ``tests/test_ppgi_*.py``):

* continuation values are one rollout per particle and candidate node;
* the acceptance test values candidate and incumbent on the same fresh streams, averaging
  ``EVAL_REPEATS`` forward passes -- a single pass let noise reject real improvements;
* nodes no particle reaches get a *virtual* belief (PGI's trick) so the backward pass turns them
  into alternatives; identical nodes are merged so that width is re-used; what a rejected pass made
  of unreached nodes is kept (it cannot change the value); exact ties between actions are broken at
  random, or sparse rewards freeze the graph into "first action everywhere";
* the root's action values of a graph no pass improved are those of the initial graph, computed
  right after the initial evaluation (so a time budget never has to wait for them at the end),
  and such a graph's root takes the best of them (one backward step at the root only).

Cost of one improvement pass: about ``|A| * n_particles * width * horizon**2 / 2`` model steps.

The solver knows nothing about manipulation: a model is any object with ``actions()`` and
``step(state, action, rng)`` (preferably also ``step_batch`` or the array protocol of
``simulator.py``); see :class:`GenerativeModel`.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Hashable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.planning.ppgi.graph import PlanStats, PolicyGraph, PolicyNode
from objcomp_replay.planning.ppgi.settings import PPGISettings
from objcomp_replay.planning.ppgi.simulator import OutOfTime, Simulator, unique_inverse

# a policy graph's layers as the passes hand them around (root layer first)
_Layers = tuple[tuple[PolicyNode, ...], ...]

__all__ = ["PPGI", "GenerativeModel"]

# Purposes of the random streams derived from the planner seed (one independent stream each).
_STREAM_RESAMPLE = 1
_STREAM_INIT = 2
_STREAM_EVAL = 3
_STREAM_BACKWARD = 4
_STREAM_ROOT = 5
_STREAM_SHARE = 6

_DEFAULTS = PPGISettings()  # the constructor's defaults, declared in settings.py

_DENSE_ROUTE = 1 << 22  # largest nodes x observation codes table routed by direct indexing
# A pass is started while at least this share of the last pass's duration is left before the
# deadline: passes vary in cost (the graph changes), so one that looks too long may still fit, and
# a cut pass only costs time the budget had granted anyway.
_START_SHARE = 0.25
# A pass is sized to fit when its predicted time exceeds this share of the time left: the
# prediction ignores terminations (an upper bound) but prices calls from a few dozen timed ones.
_FIT_MARGIN = 0.5
# The time kept free for the final evaluation, as a multiple of the initial one's: the final
# evaluation's calls are not started when predicted to end past the budget (simulator.py), so a
# reserve that a loaded machine outgrows leaves the plan with its last (biased) estimate instead
# of a fresh one (stats.final_evaluated False). 1.2 left 1 of 8 budgeted Tiger plans (test_ppgi_solver's
# slow model, 0.5 s) without it on a loaded 2-core machine; 1.5 costs a pass 0.3 evaluations.
_FINAL_RESERVE = 1.5
# Every value estimate of a budgeted plan is one forward pass (not EVAL_REPEATS) when the
# estimates at full repeats would take more than this share of the budget.
_EVAL_SHARE = 0.5


class collector_paused:  # noqa: N801 -- used as a function: ``with collector_paused(True):``
    """Pause Python's cyclic garbage collector for a budgeted plan, restoring its state after.

    Why: a full collection is a pause the solver cannot see coming. In the plain RockSample
    benchmark (docs/ppgi-generic.md, "Budget") every one of the 11 plans of 1676 over budget
    + 0.05 s had spent 0.13-0.27 s collecting. Reference counting still frees everything that is
    not in a cycle, so a plan's memory stays what it allocates; the cycles it leaves are collected
    after it returns. Only a plan with a deadline pauses it (a fixed-iteration plan has no promise
    to keep), and a plan inside a paused section (nested or another thread's) leaves the collector
    as it found it.

    A class, not a generator: re-enabling is the last thing ``__exit__`` does and allocates
    nothing after it, so the collection the pause deferred runs in the caller, not in the plan
    (a generator's exit raises StopIteration, an allocation that would start it inside).
    """

    def __init__(self, pause: bool) -> None:
        self._pause = pause and gc.isenabled()

    def __enter__(self) -> None:
        if self._pause:
            gc.disable()

    def __exit__(self, *exc: object) -> None:
        if self._pause:
            gc.enable()


@runtime_checkable
class GenerativeModel(Protocol):
    """What PPGI needs of a POMDP: its actions and a sampler of one step.

    Optional, used when present: ``step_batch(states, action, rng) -> (next_states, observations,
    rewards, terminals)`` for a list of states, or the array protocol (``states_array``,
    ``step_array``, ``observation``; see ``simulator.py``), because per-state Python calls dominate
    the cost of a particle solver. Also optional: ``leaf_value(states, discount) -> values``, the
    discounted return a default policy would collect from each state after the plan's last layer
    (states as the solver holds them). Without it the solver estimates that return itself by
    rollouts of ``rollout_depth`` steps of a default policy: the model's ``rollout_action(states,
    rng) -> actions`` when it has one, else uniformly random actions. A model whose plans' horizon
    covers its whole task says so with ``horizon_covers_task = True``: nothing beyond the last
    layer is then counted (and no rollout is paid for).
    """

    def actions(self) -> Sequence[Hashable]: ...

    def step(self, state: Any, action: Hashable,
             rng: np.random.Generator) -> tuple[Any, Hashable, float, bool]: ...


@dataclass
class _Belief:
    """Weighted particles at one node (weights are absolute probability mass in the forward pass)."""

    states: np.ndarray
    weights: np.ndarray


class _Routes:
    """A graph compiled for array routing: per layer the action index and next node of each node.

    ``route(t, nodes, codes)`` is the next-layer node of particles at ``nodes`` of layer t that made
    observations ``codes``: a (nodes x codes) table lookup, codes beyond the table (observations
    first seen after compiling, which no edge can name) taking the default edge.
    """

    def __init__(self, layers: Sequence[tuple[PolicyNode, ...]], sim: Simulator,
                 action_index: dict[Hashable, int]) -> None:
        self._sim = sim
        self._ai = action_index
        self.act: list[np.ndarray] = [np.zeros(0, np.int64)] * len(layers)
        self._table: list[Any] = [None] * len(layers)
        self._default: list[np.ndarray] = [np.zeros(0, np.int64)] * len(layers)
        for t, layer in enumerate(layers):
            self.set_layer(t, layer)

    def set_layer(self, t: int, layer: tuple[PolicyNode, ...]) -> None:
        sim = self._sim
        self.act[t] = np.array([self._ai[nd.action] for nd in layer], dtype=np.int64)
        default = np.array([nd.default for nd in layer], dtype=np.int64)
        edges = [{sim.code(o): j for o, j in nd.edges.items()} for nd in layer]
        n_codes = len(sim.keys)
        self._default[t] = default
        if len(layer) * max(n_codes, 1) <= _DENSE_ROUTE:
            table = np.repeat(default[:, None], max(n_codes, 1), axis=1)
            for n, e in enumerate(edges):
                if e:
                    table[n, np.fromiter(e.keys(), np.int64, len(e))] = np.fromiter(e.values(), np.int64, len(e))
            self._table[t] = table
        else:
            self._table[t] = edges

    def route(self, t: int, nodes: np.ndarray, codes: np.ndarray) -> np.ndarray:
        table = self._table[t]
        if isinstance(table, np.ndarray):
            width = table.shape[1]
            inside = codes < width
            if inside.all():
                return np.asarray(table[nodes, codes])
            return np.asarray(np.where(inside, table[nodes, np.minimum(codes, width - 1)],
                                       self._default[t][nodes]))
        big = int(codes.max(initial=0)) + 1
        uniq, inv = unique_inverse(nodes * big + codes)
        default = self._default[t]
        tgt = np.array([table[v // big].get(v % big, default[v // big]) for v in uniq.tolist()],
                       dtype=np.int64)
        return np.take(tgt, inv)


def checked_settings(model: Any, horizon: Any, width: Any, n_particles: Any, iterations: Any,
                     discount: Any, time_budget_s: Any) -> tuple[Hashable, ...]:
    """The model's actions, after checking the model and the planner settings (one clear
    ``InputError`` for the first bad one)."""
    if not callable(getattr(model, "actions", None)) or not callable(getattr(model, "step", None)):
        raise InputError("model must have actions() and step(state, action, rng)")
    actions = tuple(model.actions())
    if not actions:
        raise InputError("model.actions() returned no actions")
    for name, v, lo in (("horizon", horizon, 1), ("width", width, 1),
                        ("n_particles", n_particles, 1), ("iterations", iterations, 0)):
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < lo:
            raise InputError(f"{name} must be an integer >= {lo}, got {v!r}")
    if not (isinstance(discount, (int, float)) and 0.0 < float(discount) <= 1.0):
        raise InputError(f"discount must be in (0, 1], got {discount!r}")
    if time_budget_s is not None and not (float(time_budget_s) > 0.0):
        raise InputError(f"time_budget_s must be positive or None, got {time_budget_s!r}")
    return actions


@dataclass
class _Run:
    """The bookkeeping of one ``plan`` call, turned into ``PlanStats`` at the end."""

    sim: Simulator
    t0: float
    warm: bool
    share: float = 1.0
    repeats: int = 0
    passes: int = 0
    improvements: int = 0
    cut_steps: int = 0
    cut_layers: int = 0
    history: tuple[float, ...] = field(default_factory=tuple)

    def result(self, planner: PPGI, layers: _Layers, value: float, root_values: dict[Hashable, float], *,
               stopped: bool, setup: bool = True, final: bool = True) -> PolicyGraph:
        history = self.history or ((value,) if math.isfinite(value) else ())
        stats = PlanStats(iterations=self.passes, improvements=self.improvements,
                          elapsed_s=time.perf_counter() - self.t0, stopped_by_budget=stopped,
                          particle_steps=self.sim.particle_steps, value_history=history,
                          warm_started=self.warm, cut_pass_steps=self.cut_steps,
                          layers_completed=self.passes * planner.horizon + self.cut_layers,
                          cut_pass_layers=self.cut_layers, pass_share=self.share,
                          setup_complete=setup, final_evaluated=final and setup, eval_repeats=self.repeats,
                          model_calls=self.sim.clock.calls)
        return PolicyGraph(layers, 0, 0, root_value=float(value), root_action_values=root_values, stats=stats)


class PPGI:
    """Particle-based policy graph improvement over a generative POMDP model.

    ``seed`` fixes every random number: the same model, particles, parameters and seed give the same
    graph bit for bit. ``discount`` weighs the reward of layer t by ``discount**t``.

    ``time_budget_s`` is a hard promise about wall time: ``plan`` returns within it plus a few
    milliseconds of bookkeeping and whatever a model call takes beyond what the calls timed so
    far predict (the stated slack; docs/ppgi-generic.md measures it), whatever the horizon, width,
    particle count and model speed. The clock is checked before every model call, and a call
    predicted to end past the deadline is not started, and Python's cyclic garbage collector is
    paused until the plan returns (:class:`collector_paused`: a full collection was the measured
    cause of the overruns); a stage the deadline overtakes is cut and the best graph completed so
    far is returned:

    * an improvement pass that would end after the budget (less the time kept for the final
      evaluation) is discarded (``stats.cut_pass_layers`` says how many of its backward layers
      were done); ``stats.iterations`` counts the passes that completed;
    * when the initial evaluation shows that the root's valuation plus one pass cannot fit, the
      backward passes work on a share of each node's particles (``stats.pass_share`` < 1) sized to
      fit, so that at least one pass can complete; when the value estimates alone would take half
      the budget, each is one forward pass instead of ``EVAL_REPEATS`` (``stats.eval_repeats``);
    * a budget too short for the initial evaluation or the root's valuation returns the initial
      graph (``stats.setup_complete`` False; value NaN if not even the evaluation finished).

    ``planner.fixed(stats.iterations, stats.pass_share, stats.eval_repeats).plan(particles)`` re-runs exactly the
    completed passes without a clock, giving the identical graph when ``stats.setup_complete`` and
    ``stats.final_evaluated`` -- how a replay reproduces a budgeted decision.

    ``rollout_depth`` is the depth of the generic estimate of values past the horizon (see
    :class:`GenerativeModel`; 0 turns it off, as for a problem whose horizon *is* the task). It is
    used only for models without ``leaf_value`` that do not declare ``horizon_covers_task``.
    """

    def __init__(self, model: Any, horizon: int = _DEFAULTS.horizon, width: int = _DEFAULTS.width,
                 n_particles: int = _DEFAULTS.n_particles, iterations: int = _DEFAULTS.iterations,
                 discount: float = _DEFAULTS.discount, seed: int = 0,
                 time_budget_s: float | None = _DEFAULTS.time_budget_s, *,
                 rollout_depth: int = _DEFAULTS.rollout_depth,
                 pass_share: float | None = None, eval_repeats: int | None = None) -> None:
        actions = checked_settings(model, horizon, width, n_particles, iterations, discount, time_budget_s)
        if not isinstance(rollout_depth, (int, np.integer)) or isinstance(rollout_depth, bool) or rollout_depth < 0:
            raise InputError(f"rollout_depth must be an integer >= 0, got {rollout_depth!r}")
        if pass_share is not None and not (0.0 < float(pass_share) <= 1.0):
            raise InputError(f"pass_share must be in (0, 1] or None, got {pass_share!r}")
        try:
            self._action_index = {a: i for i, a in enumerate(actions)}
        except TypeError as exc:
            raise InputError(f"actions must be hashable: {exc}") from exc
        self.model = model
        self.actions = actions
        self.horizon = int(horizon)
        self.width = int(width)
        self.n_particles = int(n_particles)
        self.iterations = int(iterations)
        self.discount = float(discount)
        self.seed = int(seed)
        self.time_budget_s = None if time_budget_s is None else float(time_budget_s)
        self.rollout_depth = int(rollout_depth)
        self.pass_share = None if pass_share is None else float(pass_share)
        if eval_repeats is not None and (not isinstance(eval_repeats, (int, np.integer)) or eval_repeats < 1):
            raise InputError(f"eval_repeats must be an integer >= 1 or None, got {eval_repeats!r}")
        self.eval_repeats = None if eval_repeats is None else int(eval_repeats)
        self._disc = self.discount ** np.arange(self.horizon + 1)

    EVAL_REPEATS = 4  # forward passes averaged per value estimate (see _evaluate)

    @classmethod
    def from_settings(cls, model: Any, settings: PPGISettings, seed: int = 0) -> PPGI:
        """A planner with the settings of ``settings`` (the one place PPGI's settings are declared)."""
        return cls(model, horizon=settings.horizon, width=settings.width, n_particles=settings.n_particles,
                   iterations=settings.iterations, discount=settings.discount, seed=seed,
                   time_budget_s=settings.time_budget_s, rollout_depth=settings.rollout_depth)

    @property
    def settings(self) -> PPGISettings:
        """This planner's settings as one value (what a recording or a config stores)."""
        return PPGISettings(horizon=self.horizon, width=self.width, n_particles=self.n_particles,
                            iterations=self.iterations, discount=self.discount,
                            time_budget_s=self.time_budget_s, rollout_depth=self.rollout_depth)

    def fixed(self, iterations: int, pass_share: float = 1.0, eval_repeats: int | None = None) -> PPGI:
        """The same planner with exactly ``iterations`` passes and no clock (replays of budgeted
        plans; ``pass_share`` and ``eval_repeats`` are the recorded ``stats`` fields)."""
        return PPGI(self.model, horizon=self.horizon, width=self.width, n_particles=self.n_particles,
                    iterations=iterations, discount=self.discount, seed=self.seed, time_budget_s=None,
                    rollout_depth=self.rollout_depth, pass_share=pass_share,
                    eval_repeats=self.EVAL_REPEATS if eval_repeats is None else eval_repeats)

    # ------------------------------------------------------------------ public
    def plan(self, particles: Any, warm_start: PolicyGraph | None = None) -> PolicyGraph:
        """Improve a policy graph for the belief given by ``particles``.

        ``particles`` is a list of states (equally weighted) or a tuple ``(states, weights)``. When
        their number differs from ``n_particles`` they are resampled (systematically) to it.
        ``warm_start`` is a graph from an earlier call, usually after ``advance``: its remaining
        layers seed the new graph (shifted to the root, a fresh last layer appended), so a receding
        horizon keeps what was already planned instead of starting from a random graph.
        """
        t0 = time.perf_counter()
        with collector_paused(self.time_budget_s is not None):  # from the clock's start
            sim = Simulator(self.model, self.actions, self.rollout_depth)
            states, weights = self._prepare_particles(particles, sim)
            if warm_start is not None:
                if not isinstance(warm_start, PolicyGraph):
                    raise InputError(f"warm_start must be a PolicyGraph, got {type(warm_start).__name__}")
                layers = self._warm_layers(warm_start, self._rng(_STREAM_INIT))
            else:
                layers = self._random_layers(self._rng(_STREAM_INIT))
            hard = None if self.time_budget_s is None else t0 + self.time_budget_s
            run = _Run(sim=sim, t0=t0, warm=warm_start is not None)
            sim.deadline = hard  # every model call of the plan checks it (OutOfTime)
            try:
                return self._plan(run, layers, states, weights, hard)
            finally:
                sim.deadline = None

    def _plan(self, run: _Run, layers: _Layers, states: np.ndarray, weights: np.ndarray,
              hard: float | None) -> PolicyGraph:
        """The stages of a plan under an optional hard deadline ``hard`` (perf_counter time).

        Stages: the initial evaluation, the root's action values, the improvement passes, the final
        evaluation. Each is cut by ``OutOfTime`` when the deadline passes, and the plan then returns
        the best graph completed so far (see the class docstring for what each cut leaves).
        """
        sim = run.sim
        best_layers = layers
        t_eval = time.perf_counter()
        repeats = self.eval_repeats
        try:
            first = self._forward(sim, _Routes(best_layers, sim, self._action_index), states, weights,
                                  self._rng(_STREAM_EVAL, 0, 0))
            if repeats is None:
                # Under a budget where the value estimates alone would eat a large part of it (four
                # per pass and two more), every estimate of this plan is a single forward pass.
                one = time.perf_counter() - t_eval
                tight = (self.time_budget_s is not None
                         and 4 * self.EVAL_REPEATS * one > _EVAL_SHARE * self.time_budget_s)
                repeats = 1 if tight else self.EVAL_REPEATS
            run.repeats = repeats
            best_value, best_beliefs = self._evaluate(sim, best_layers, states, weights, 0, repeats, first)
        except OutOfTime:  # not even the initial graph could be valued: return it as it is
            return run.result(self, best_layers, math.nan, {}, stopped=True, setup=False)
        eval_s = time.perf_counter() - t_eval
        # what the final evaluation will cost, kept free at the end of the budget
        reserve = _FINAL_RESERVE * eval_s
        share = self.pass_share
        if share is None:
            share = 1.0 if hard is None else self._fitted_share(sim, best_layers, best_beliefs,
                                                                hard - reserve - time.perf_counter(), repeats)
        run.share = share
        try:
            root = self._improve_layer(sim, _Routes(best_layers, sim, self._action_index), best_layers, 0,
                                       self._shrunk(best_beliefs, share, -1), self._rng(_STREAM_ROOT))[0]
        except OutOfTime:  # the root's actions could not be valued: the initial graph, its value
            return run.result(self, best_layers, best_value, {}, stopped=True, setup=False)
        best_root_values = dict(root.action_values)
        history = [best_value]
        improvements = it_done = 0
        stopped = False
        last_pass = 0.0
        deadline = None if hard is None else hard - reserve
        for it in range(self.iterations):
            if deadline is not None and time.perf_counter() + _START_SHARE * last_pass > deadline:
                stopped = True  # too little time left for a pass to have a chance to finish
                break
            t_pass = time.perf_counter()
            steps_before = sim.particle_steps
            sim.deadline = deadline
            layers_done: list[int] = []
            try:
                rng = self._rng(_STREAM_BACKWARD, it)
                beliefs = self._shrunk(self._fill_unreached(sim, best_layers, best_beliefs, rng), share, it)
                cand = self._backward(sim, best_layers, beliefs, rng, layers_done)
                # Candidate and incumbent are valued on the same fresh random stream: a fixed stream
                # would let a graph that is merely lucky on it block every later improvement.
                value, cand_beliefs = self._evaluate(sim, cand, states, weights, it + 1, repeats)
                incumbent, _ = self._evaluate(sim, best_layers, states, weights, it + 1, repeats)
            except OutOfTime:
                stopped = True
                run.cut_steps = sim.particle_steps - steps_before
                run.cut_layers = len(layers_done)
                break
            finally:
                sim.deadline = hard
            it_done += 1
            if value > incumbent:
                best_layers, best_value, best_beliefs = cand, value, cand_beliefs
                best_root_values = dict(cand[0][0].action_values)
                improvements += 1
            else:
                # Rejected, but what the pass made of nodes the belief never reaches is kept: the
                # value cannot change (no particle visits them), and those nodes are the
                # alternatives later passes build on, which a rejection would otherwise discard.
                best_layers = tuple(
                    tuple(cand[t][n] if best_beliefs[t][n] is None else node for n, node in enumerate(layer))
                    for t, layer in enumerate(best_layers))
            history.append(best_value)
            last_pass = time.perf_counter() - t_pass
        run.passes, run.improvements, run.history = it_done, improvements, tuple(history)
        if improvements == 0:
            # No pass was kept (too little time, or none beat the initial graph): the root at least
            # takes its best action against the graph below, valued right after the initial
            # evaluation, instead of the initial graph's random one.
            best_layers = ((root,),) + best_layers[1:]
        # The value reported is a fresh estimate: the kept graph's last estimate won a comparison,
        # so it is biased upwards (more so the more passes were tried). Its stream depends on the
        # passes completed only, so a fixed-iteration replay of a budgeted plan draws the same.
        try:
            final_value, _ = self._evaluate(sim, best_layers, states, weights, it_done + 1, repeats)
        except OutOfTime:  # the reserve was too small (a model slower now): the kept estimate
            return run.result(self, best_layers, best_value, best_root_values, stopped=True,
                              final=False)
        return run.result(self, best_layers, float(final_value), best_root_values, stopped=stopped)

    def _fitted_share(self, sim: Simulator, layers: _Layers, beliefs: list[list[_Belief | None]],
                      available_s: float, repeats: int) -> float:
        """The share of each node's particles the backward passes use so that the root's valuation
        and one pass fit in ``available_s`` seconds (1.0 when they fit whole).

        The prediction counts the model calls and state steps of the root valuation and of one pass
        (terminations ignored: an upper bound) and prices them with the call timings of the initial
        evaluation (``CallClock``). Fewer particles per node save steps, not calls; the share never
        leaves a node without a particle. Budgets shorter than what remains are cut anyway.
        """
        per_call, per_step = sim.clock.coefficients()
        calls, steps = self._pass_cost(sim, layers, beliefs, repeats)
        full = per_call * calls + per_step * steps
        if full <= _FIT_MARGIN * available_s:
            return 1.0
        room = _FIT_MARGIN * available_s - per_call * calls
        share = room / (per_step * steps) if per_step > 0 and room > 0 else 0.0
        floor = 1.0 / max(1, self.n_particles)
        return float(min(1.0, max(floor, share)))

    def _pass_cost(self, sim: Simulator, layers: _Layers, beliefs: list[list[_Belief | None]],
                   repeats: int) -> tuple[float, float]:
        """(model calls, state steps) of the root valuation plus one backward pass, at full size."""
        A = len(self.actions)
        h = len(layers)
        D = sim.rollout_depth
        k = max(1, self.n_particles // self.width)
        array = sim.array
        calls = steps = 0.0
        for t in range(h):
            m = sum(b.states.shape[0] for b in beliefs[t] if b is not None)
            m += k * sum(1 for b in beliefs[t] if b is None)  # virtual beliefs of unreached nodes
            if t == 0:
                m *= 2  # the root is valued once more before the passes
            n_next = len(layers[t + 1]) if t + 1 < h else 0
            later = h - 1 - t
            steps += m * A * (1 + n_next * (later + D) + (D if n_next == 0 else 0))
            per_layer = 1 if array else min(A, max(1, n_next))
            calls += (2 if t == 0 else 1) * ((1 if array else A) + later * per_layer
                                             + D * (1 if array else A))
        # the two evaluations of a pass
        R = 2 * repeats
        steps += R * self.n_particles * (h + D)
        calls += R * (h + D) * (1 if array else min(A, self.width))
        return calls, steps

    def _shrunk(self, beliefs: list[list[_Belief | None]], share: float, index: int
                ) -> list[list[_Belief | None]]:
        """Beliefs cut to ``share`` of their particles each (systematic resampling, mass kept), on
        a stream of their own so the pass's draws stay those of a full-size pass. Share 1: as is."""
        if share >= 1.0:
            return beliefs
        rng = self._rng(_STREAM_SHARE, index + 1)
        out: list[list[_Belief | None]] = []
        for layer in beliefs:
            row: list[_Belief | None] = []
            for b in layer:
                m = 0 if b is None else b.states.shape[0]
                keep = max(1, int(math.ceil(share * m)))
                if b is None or keep >= m:
                    row.append(b)
                    continue
                tot = float(b.weights.sum())
                w = b.weights / tot if tot > 0 else np.full(m, 1.0 / m)
                pick = _systematic_resample(w, keep, rng)
                row.append(_Belief(b.states[pick], np.full(keep, (tot if tot > 0 else 1.0) / keep)))
            out.append(row)
        return out

    # --------------------------------------------------------------- particles
    def _rng(self, purpose: int, index: int = 0, sub: int = 0) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence([self.seed & 0xFFFFFFFFFFFFFFFF, purpose, index, sub]))

    def _prepare_particles(self, particles: Any, sim: Simulator) -> tuple[np.ndarray, np.ndarray]:
        """Normalise the caller's belief to ``n_particles`` weighted states (the solver's array)."""
        if (isinstance(particles, tuple) and len(particles) == 2
                and isinstance(particles[0], (list, tuple, np.ndarray))
                and np.ndim(particles[1]) == 1 and len(particles[1]) == len(particles[0])):
            states = list(particles[0])
            weights = np.asarray(particles[1], dtype=np.float64)
        else:
            try:
                states = list(particles)
            except TypeError as exc:
                raise InputError("particles must be a list of states or a (states, weights) tuple") from exc
            weights = np.full(len(states), 1.0, dtype=np.float64)
        if not states:
            raise InputError("particles is empty")
        if not np.all(np.isfinite(weights)) or np.any(weights < 0) or weights.sum() <= 0:
            raise InputError("particle weights must be finite, non-negative and not all zero")
        weights = weights / weights.sum()
        S = sim.states(states)
        if len(states) != self.n_particles:
            idx = _systematic_resample(weights, self.n_particles, self._rng(_STREAM_RESAMPLE))
            S = S[idx]
            weights = np.full(self.n_particles, 1.0 / self.n_particles)
        return S, weights

    # ------------------------------------------------------------------ graphs
    def _random_layers(self, rng: np.random.Generator) -> tuple[tuple[PolicyNode, ...], ...]:
        """A random initial graph: random actions, every edge the default to a random next node."""
        layers = []
        for t in range(self.horizon):
            n_nodes = 1 if t == 0 else self.width
            n_next = self.width if t + 1 < self.horizon else 0
            layers.append(tuple(self._random_node(rng, n_next) for _ in range(n_nodes)))
        return tuple(layers)

    def _random_node(self, rng: np.random.Generator, n_next: int) -> PolicyNode:
        a = self.actions[int(rng.integers(len(self.actions)))]
        return PolicyNode(action=a, edges={}, default=int(rng.integers(n_next)) if n_next else 0)

    def _warm_layers(self, graph: PolicyGraph, rng: np.random.Generator) -> tuple[tuple[PolicyNode, ...], ...]:
        """Shift a previous graph's remaining layers to the root and fit them to this planner.

        Actions no longer offered (action sets are recomputed per step) are replaced by random
        ones; layers are cut or padded with random nodes to ``width``; missing last layers are
        appended at random, for the backward pass to fill in.
        """
        old_layer, old_node = graph.position
        src = graph.layers
        allowed = self._action_index
        layers: list[tuple[PolicyNode, ...]] = []
        for t in range(self.horizon):
            n_nodes = 1 if t == 0 else self.width
            n_next = self.width if t + 1 < self.horizon else 0
            k = old_layer + t
            if k < len(src):
                old = (src[k][old_node],) if t == 0 else src[k][:n_nodes]
            else:
                old = ()
            nodes = []
            for nd in old:
                try:
                    known = nd.action in allowed
                except TypeError:
                    known = False
                action = nd.action if known else self._random_node(rng, 0).action
                if n_next:
                    edges = {o: int(j) for o, j in nd.edges.items() if j < n_next}
                    default = int(nd.default) if (k + 1 < len(src) and nd.default < n_next) \
                        else int(rng.integers(n_next))
                else:
                    edges, default = {}, 0
                nodes.append(PolicyNode(action=action, edges=edges, default=default))
            while len(nodes) < n_nodes:
                nodes.append(self._random_node(rng, n_next))
            layers.append(tuple(nodes))
        return tuple(layers)

    # ----------------------------------------------------------------- passes
    def _evaluate(self, sim: Simulator, layers: _Layers, states: np.ndarray, weights: np.ndarray, index: int,
                  repeats: int | None = None, first: tuple[float, list[Any]] | None = None
                  ) -> tuple[float, list[list[_Belief | None]]]:
        """Value of a graph averaged over ``repeats`` (default ``EVAL_REPEATS``) forward passes on
        streams fixed by ``index``; ``first`` is the result of the first pass when already run.

        Acceptance compares two such estimates; a forward pass costs about 1/(|A| width horizon / 2)
        of a backward pass, so repeating it is a cheap way to stop noise from rejecting real
        improvements (or accepting lucky ones). The beliefs returned are those of the first pass.
        """
        repeats = self.EVAL_REPEATS if repeats is None else repeats
        routes = _Routes(layers, sim, self._action_index)
        if first is None:
            first = self._forward(sim, routes, states, weights, self._rng(_STREAM_EVAL, index, 0))
        value, visits = first
        for r in range(1, repeats):
            value += self._forward(sim, routes, states, weights, self._rng(_STREAM_EVAL, index, r))[0]
        beliefs = [_split_by_node(S, w, nodes, len(layer)) for (S, w, nodes), layer in zip(visits, layers)]
        beliefs += [[None] * len(layer) for layer in layers[len(visits):]]
        return value / repeats, beliefs

    def _forward(self, sim: Simulator, routes: _Routes, states: np.ndarray, weights: np.ndarray,
                 rng: np.random.Generator) -> tuple[float, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
        """Push the belief through the graph: its value and, per layer, (states, weights, nodes)."""
        visits: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        value = 0.0
        for t, S, nodes, w, rew in self._walk(sim, routes, 0, np.zeros(states.shape[0], np.int64),
                                              states, weights, rng):
            visits.append((S, w, nodes))
            value += self._disc[t] * float(np.dot(w, rew))
        return value, visits

    def _walk(self, sim: Simulator, routes: _Routes, t0: int, nodes: np.ndarray, S: np.ndarray,
              tag: np.ndarray, rng: np.random.Generator
              ) -> Iterator[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Move particles through the graph from layer ``t0`` to the end, one model call per layer.

        Yields (t, states, nodes, tag, rewards) for every layer t the particles still alive reach,
        ``tag`` being a per-particle array carried along (weights, or indices into the caller's
        arrays); terminal particles leave after the layer in which they terminate.
        """
        for t in range(t0, self.horizon):
            ns, codes, rew, term = sim.step(S, routes.act[t][nodes], rng)
            if t + 1 >= self.horizon:
                yield t, S, nodes, tag, self._with_leaf(sim, rew, ns, term, rng)
                return
            yield t, S, nodes, tag, rew
            if term.any():
                keep = ~term
                ns, codes, tag, nodes = ns[keep], codes[keep], tag[keep], nodes[keep]
                if nodes.size == 0:
                    return
            nodes = routes.route(t, nodes, codes)
            S = ns

    def _with_leaf(self, sim: Simulator, rew: np.ndarray, ns: np.ndarray, term: np.ndarray,
                   rng: np.random.Generator) -> np.ndarray:
        """Last-layer rewards plus the discounted leaf value of the states still running (a
        model's ``leaf_value`` or the generic rollouts, ``Simulator.leaf``; unchanged without)."""
        if not ns.shape[0]:
            return rew
        leaf: np.ndarray | None
        if sim.leaf_kind == "rollout":  # terminal states need no rollout
            leaf = np.zeros(ns.shape[0])
            alive = np.flatnonzero(~term)
            if alive.size:
                leaf[alive] = sim.rollout_values(ns[alive], self.discount, rng)
        else:
            leaf = sim.leaf(ns, self.discount, rng)
        if leaf is None:
            return rew
        out: np.ndarray = rew + self.discount * np.where(term, 0.0, leaf)
        return out

    def _fill_unreached(self, sim: Simulator, layers: _Layers, beliefs: list[list[_Belief | None]],
                        rng: np.random.Generator) -> list[list[_Belief | None]]:
        """Give nodes no particle reaches a plausible belief, so the backward pass makes them useful.

        Following PGI, an unreached node gets the belief that follows an action and a sampled
        observation at a node of the previous layer -- half the time a node the real belief
        reaches, otherwise any node with a (real or virtual) belief, so that chains of alternative
        nodes can form. Such nodes are distinct alternatives later passes may route observations
        to; their virtual particles never enter the value estimate. Half the time the action is the
        source node's own: the belief of one of its observations alone, which lets the next pass
        split observations that currently share a node (the way out of "listen forever").
        """
        out = [list(layer) for layer in beliefs]
        k = max(1, self.n_particles // self.width)
        n_act = len(self.actions)
        for t in range(1, len(layers)):
            real = [n for n, b in enumerate(beliefs[t - 1]) if b is not None]
            anywhere = [n for n, b in enumerate(out[t - 1]) if b is not None]
            if not anywhere:
                break
            for n in range(len(layers[t])):
                if out[t][n] is not None:
                    continue
                for _attempt in range(3):
                    # Half the time from anywhere, so chains of alternative nodes can also form.
                    pool = real if real and rng.random() < 0.5 else anywhere
                    q = pool[int(rng.integers(len(pool)))]
                    src = out[t - 1][q]
                    if src is None:  # the pools hold indices of filled nodes only
                        raise RuntimeError(f"PPGI bug: layer {t - 1} node {q} has no belief to branch from")
                    own = rng.random() < 0.5
                    ai = self._action_index[layers[t - 1][q].action] if own else int(rng.integers(n_act))
                    m = src.states.shape[0]
                    ns, codes, _, term = sim.step(src.states, np.full(m, ai, np.int64), rng)
                    alive = np.flatnonzero(~term)
                    if alive.size == 0:
                        continue
                    uniq, inv = np.unique(codes[alive], return_inverse=True)
                    inv = inv.reshape(-1)
                    mass = np.bincount(inv, weights=src.weights[alive], minlength=uniq.size)
                    if mass.sum() <= 0:
                        mass = np.bincount(inv, minlength=uniq.size).astype(np.float64)
                    g = int(rng.choice(uniq.size, p=mass / mass.sum()))
                    chosen = alive[inv == g]
                    w = src.weights[chosen]
                    w = w / w.sum() if w.sum() > 0 else np.full(chosen.size, 1.0 / chosen.size)
                    pick = _systematic_resample(w, k, rng)
                    out[t][n] = _Belief(ns[chosen[pick]], np.full(k, 1.0 / k))
                    break
        return out

    def _backward(self, sim: Simulator, layers: _Layers, beliefs: list[list[_Belief | None]],
                  rng: np.random.Generator, done: list[int] | None = None) -> _Layers:
        """Re-choose actions and edges from the last layer to the root (lower layers first);
        ``done`` collects the layers finished (what a cut pass got through)."""
        new = list(layers)
        routes = _Routes(new, sim, self._action_index)
        for t in range(len(layers) - 1, -1, -1):
            new[t] = self._improve_layer(sim, routes, tuple(new), t, beliefs, rng)
            routes.set_layer(t, new[t])
            if done is not None:
                done.append(t)
        return _merge_duplicates(tuple(new))

    def _improve_layer(self, sim: Simulator, routes: _Routes, layers: _Layers, t: int,
                       beliefs: list[list[_Belief | None]],
                       rng: np.random.Generator) -> tuple[PolicyNode, ...]:
        """Best action and edges for every node of layer ``t`` given the (fixed) layers below.

        For node q with particles b and action a, the particles are stepped once; the ones that make
        observation o are rolled out through each candidate next node q' (one sample per particle and
        candidate), and o's edge goes to the q' with the highest weighted return. The value of a is
        its expected reward plus the discounted sum over o of these maxima. In arrays: group
        g = (node, action), key = (g, o); sums[key, q'] = sum of w r over the key's particles.
        """
        nodes = layers[t]
        A = len(self.actions)
        filled = {n: b for n, b in enumerate(beliefs[t]) if b is not None and b.states.shape[0]}
        todo = list(filled)
        if not todo:
            return tuple(nodes)
        has_next = t + 1 < len(layers)
        n_next = len(layers[t + 1]) if has_next else 0
        # batch: for every node with particles, every action, every particle
        S_all = np.concatenate([filled[n].states for n in todo])
        w_parts, src, acts, grp = [], [], [], []
        off = 0
        for k, n in enumerate(todo):
            b = filled[n]
            m = b.states.shape[0]
            tot = b.weights.sum()
            w_parts.append(b.weights / tot if tot > 0 else np.full(m, 1.0 / m))
            src.append(np.tile(np.arange(off, off + m), A))
            a_idx = np.repeat(np.arange(A), m)
            acts.append(a_idx)
            grp.append(k * A + a_idx)
            off += m
        w_all = np.concatenate(w_parts)
        src_i = np.concatenate(src)
        act_i = np.concatenate(acts)
        grp_i = np.concatenate(grp)
        W = w_all[src_i]
        G = len(todo) * A
        ns, codes, rew, term = sim.step(S_all[src_i], act_i, rng)
        if not has_next:
            rew = self._with_leaf(sim, rew, ns, term, rng)
        q: np.ndarray = np.bincount(grp_i, weights=W * rew, minlength=G).astype(np.float64)
        default = np.repeat(np.array([nodes[n].default for n in todo], np.int64), A)
        key_u = np.zeros(0, np.int64)
        key_choice = np.zeros(0, np.int64)
        C = max(len(sim.keys), 1)
        if has_next:
            alive = np.flatnonzero(~term)
            if alive.size:
                nA = alive.size
                start = np.repeat(np.arange(n_next, dtype=np.int64), nA)
                R = self._simulate(sim, routes, t + 1, start, ns[np.tile(alive, n_next)],
                                   rng).reshape(n_next, nA)  # one gather of the alive rows per next node
                C = max(len(sim.keys), 1)
                key_u, inv = unique_inverse(grp_i[alive] * C + codes[alive])
                K = key_u.size
                wa = W[alive]
                sums = np.empty((K, n_next))
                for c in range(n_next):
                    sums[:, c] = np.bincount(inv, weights=wa * R[c], minlength=K)
                key_choice = np.argmax(sums, axis=1)
                key_g = key_u // C
                q += self.discount * np.bincount(key_g, weights=sums[np.arange(K), key_choice], minlength=G)
                dsum = np.empty((G, n_next))
                for c in range(n_next):
                    dsum[:, c] = np.bincount(key_g, weights=sums[:, c], minlength=G)
                seen = np.bincount(key_g, minlength=G) > 0
                default = np.where(seen, np.argmax(dsum, axis=1), default)
        qs_all = q.reshape(len(todo), A)
        out = list(nodes)
        for k, n in enumerate(todo):
            qs = qs_all[k]
            top = float(qs.max())
            tied = np.flatnonzero(qs >= top - 1e-9 * max(1.0, abs(top)))
            # Exact ties (typically: nothing within reach pays yet) are broken at random, so that
            # sparse-reward problems do not freeze into "first action everywhere".
            pick = int(tied[0]) if tied.size == 1 else int(tied[rng.integers(tied.size)])
            g = k * A + pick
            edges: dict[Hashable, int] = {}
            if key_u.size:
                lo, hi = np.searchsorted(key_u, [g * C, (g + 1) * C])
                keys = sim.keys
                edges = {keys[int(c)]: int(j) for c, j in zip((key_u[lo:hi] - g * C).tolist(),
                                                               key_choice[lo:hi].tolist())}
            av = {a: float(v) for a, v in zip(self.actions, qs.tolist())}
            out[n] = PolicyNode(action=self.actions[pick], edges=edges,
                                default=int(default[g]) if has_next else 0, value=top,
                                action_values=av)
        return tuple(out)

    def _simulate(self, sim: Simulator, routes: _Routes, t0: int, start_nodes: np.ndarray,
                  states: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Discounted return (relative to layer ``t0``) of each state following the graph from its node.

        All trajectories advance layer by layer together: one model call per distinct action and
        layer, whatever the number of trajectories and nodes.
        """
        values = np.zeros(start_nodes.size, dtype=np.float64)
        for t, _, _, idx, rew in self._walk(sim, routes, t0, start_nodes, states,
                                            np.arange(start_nodes.size), rng):
            values[idx] += self._disc[t - t0] * rew
        return values


def _split_by_node(S: np.ndarray, w: np.ndarray, nodes: np.ndarray, n_nodes: int) -> list[_Belief | None]:
    """Per node of a layer, the particles of a forward pass that reached it (None if none)."""
    out: list[_Belief | None] = [None] * n_nodes
    if nodes.size == 0:
        return out
    order = np.argsort(nodes, kind="stable")
    bounds = np.searchsorted(nodes[order], np.arange(n_nodes + 1))
    for n in range(n_nodes):
        sel = order[bounds[n]:bounds[n + 1]]
        if sel.size:
            out[n] = _Belief(S[sel], w[sel])
    return out


def _merge_duplicates(layers: tuple[tuple[PolicyNode, ...], ...]) -> tuple[tuple[PolicyNode, ...], ...]:
    """Point every edge at the first of identical nodes (same action, edges and default edge).

    Identical nodes are identical sub-policies, so the graph's value is unchanged; the duplicates
    become unreached, get a fresh belief in the next pass and so turn wasted width into new
    alternatives (PGI's way of escaping a graph that has stopped improving).
    """
    out = list(layers)
    for t in range(len(out) - 1, 0, -1):
        first: dict[tuple[Any, ...], int] = {}
        remap = []
        for j, nd in enumerate(out[t]):
            key = (nd.action, frozenset(nd.edges.items()), nd.default)
            remap.append(first.setdefault(key, j))
        if all(r == j for j, r in enumerate(remap)):
            continue
        out[t - 1] = tuple(
            PolicyNode(action=nd.action, edges={o: remap[j] for o, j in nd.edges.items()},
                       default=remap[nd.default], value=nd.value, action_values=nd.action_values)
            for nd in out[t - 1])
    return tuple(out)


def _systematic_resample(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``n`` equally weighted draws; systematic resampling keeps the variance lowest."""
    cum = np.cumsum(weights)
    cum[-1] = 1.0
    positions = (rng.random() + np.arange(n)) / n
    return np.minimum(np.searchsorted(cum, positions, side="right"), len(weights) - 1)
