"""BASELINE ONLY: the PPGI solver (and RockSample step) as they were before the vectorised passes.

Kept verbatim for ``ppgi_bench.py``, which measures the current solver against it in the same run;
nothing in the package imports it. The original module docstring follows.

Particle-based policy graph improvement (PPGI), a generic online POMDP solver.

The paper plans with PPGI (Pajarinen & Kyrki 2017) because its beliefs are weighted particles of
object compositions: no explicit transition or observation matrices exist, only a simulator. PPGI
keeps a finite-horizon policy as a *layered policy graph* -- ``horizon`` layers, the first holding
only the root, the others at most ``width`` nodes; each node has one action and an out-edge per
observation into the next layer -- and improves it by alternating

* a **forward pass** that pushes the belief particles through the graph (every node collects the
  weighted particles that reach it) and estimates the graph's value, and
* a **backward pass** that, from the last layer to the root, re-chooses every node's action and,
  for every observation sampled after that action, the next-layer node whose sub-policy has the
  highest Monte Carlo value for the particles that made that observation.

A new graph replaces the best one only if its forward-pass value estimate is higher. Observations
may be high-dimensional (every state a different one), so only observations actually sampled get
an explicit edge; every node also has a *default edge* for any other observation.

Choices this implementation makes where the method leaves freedom (each one measured on Tiger and
RockSample against exact optima, see ``tests/test_ppgi_*.py``):

* continuation values are one rollout per particle and candidate node, every candidate on the same
  random stream (common random numbers), so edge choices compare sub-policies, not luck;
* the acceptance test values candidate and incumbent on the same fresh streams, averaging
  ``EVAL_REPEATS`` forward passes -- a single pass let noise reject real improvements;
* nodes no particle reaches get a *virtual* belief (PGI's trick) so the backward pass turns them
  into alternatives; identical nodes are merged so that width is re-used; what a rejected pass made
  of unreached nodes is kept (it cannot change the value); exact ties between actions are broken at
  random, or sparse rewards freeze the graph into "first action everywhere".

Cost of one improvement pass: about ``|A| * n_particles * width * horizon**2 / 2`` model steps.

The solver knows nothing about manipulation: a model is any object with ``actions()`` and
``step(state, action, rng)`` (and, preferably, a vectorised ``step_batch``); see
:class:`GenerativeModel`.
"""

from __future__ import annotations

import time
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from objcomp_replay.errors import InputError

__all__ = ["PPGI", "GenerativeModel", "PlanStats", "PolicyGraph", "PolicyNode"]

# Purposes of the random streams derived from the planner seed (one independent stream each).
_STREAM_RESAMPLE = 1
_STREAM_INIT = 2
_STREAM_EVAL = 3
_STREAM_BACKWARD = 4
_STREAM_ROOT = 5


@runtime_checkable
class GenerativeModel(Protocol):
    """What PPGI needs of a POMDP: its actions and a sampler of one step.

    ``step_batch(states, action, rng) -> (next_states, observations, rewards, terminals)`` is
    optional; when present it is used for every group of particles that take the same action,
    because per-state Python calls dominate the cost of a particle solver.
    """

    def actions(self) -> Sequence[Hashable]: ...

    def step(self, state: Any, action: Hashable,
             rng: np.random.Generator) -> tuple[Any, Hashable, float, bool]: ...


# The policy graph types and the helpers that did not change are imported, not copied.
from objcomp_replay.planning.ppgi.graph import PlanStats, PolicyGraph, PolicyNode  # noqa: E402
from objcomp_replay.planning.ppgi.solver import PPGI as _Current  # noqa: E402
from objcomp_replay.planning.ppgi.solver import (  # noqa: E402
    _merge_duplicates,
    _systematic_resample,
    checked_settings,
)


@dataclass
class _Belief:
    """Weighted particles at one node (weights are absolute probability mass in the forward pass)."""

    states: list
    weights: np.ndarray


class PPGI:
    """Particle-based policy graph improvement over a generative POMDP model.

    ``seed`` fixes every random number: the same model, particles, parameters and seed give the same
    graph bit for bit (unless ``time_budget_s`` cuts the iterations, which depends on the clock).
    ``discount`` weighs the reward of layer t by ``discount**t``.

    ``time_budget_s`` bounds the improvement loop: a pass is not started when the time used plus the
    duration of the previous pass would exceed it. The first pass always runs, so a budget below the
    cost of one pass (about ``|A| * n_particles * width * horizon**2 / 2`` model steps) is overrun.
    """

    def __init__(self, model: Any, horizon: int = 5, width: int = 5, n_particles: int = 500,
                 iterations: int = 20, discount: float = 1.0, seed: int = 0,
                 time_budget_s: float | None = None) -> None:
        actions = checked_settings(model, horizon, width, n_particles, iterations, discount, time_budget_s)
        self.model = model
        self.actions = actions
        self.horizon = int(horizon)
        self.width = int(width)
        self.n_particles = int(n_particles)
        self.iterations = int(iterations)
        self.discount = float(discount)
        self.seed = int(seed)
        self.time_budget_s = None if time_budget_s is None else float(time_budget_s)
        batch = getattr(model, "step_batch", None)
        self._step_batch = batch if callable(batch) else None
        self._particle_steps = 0

    EVAL_REPEATS = 4  # forward passes averaged per value estimate (see _evaluate)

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
        self._particle_steps = 0
        states, weights = self._prepare_particles(particles)
        if warm_start is not None:
            if not isinstance(warm_start, PolicyGraph):
                raise InputError(f"warm_start must be a PolicyGraph, got {type(warm_start).__name__}")
            layers = self._warm_layers(warm_start, self._rng(_STREAM_INIT))
        else:
            layers = self._random_layers(self._rng(_STREAM_INIT))

        best_layers = layers
        best_value, best_beliefs = self._evaluate(best_layers, states, weights, 0)
        best_root_values: dict[Hashable, float] | None = None
        history = [best_value]
        improvements = 0
        it_done = 0
        stopped = False
        last_pass = 0.0
        for it in range(self.iterations):
            if (self.time_budget_s is not None and it > 0
                    and time.perf_counter() - t0 + last_pass > self.time_budget_s):
                stopped = True  # the next pass would overrun the budget (it costs about the last one)
                break
            t_pass = time.perf_counter()
            rng = self._rng(_STREAM_BACKWARD, it)
            beliefs = self._fill_unreached(best_layers, best_beliefs, rng)
            cand = self._backward(best_layers, beliefs, rng)
            # Candidate and incumbent are valued on the same fresh random stream: a fixed stream
            # would let a graph that is merely lucky on it block every later improvement.
            value, cand_beliefs = self._evaluate(cand, states, weights, it + 1)
            incumbent, _ = self._evaluate(best_layers, states, weights, it + 1)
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
        if best_root_values is None:
            # The kept graph came from no backward pass of this call (initial or warm-start graph):
            # value its root's actions against its own lower layers so a replay still sees them.
            root = self._improve_layer(best_layers, 0, best_beliefs, self._rng(_STREAM_ROOT))[0]
            best_root_values = dict(root.action_values)
        # The value reported is a fresh estimate: the kept graph's last estimate won a comparison,
        # so it is biased upwards (more so the more passes were tried).
        final_value, _ = self._evaluate(best_layers, states, weights, self.iterations + 1)
        stats = PlanStats(iterations=it_done, improvements=improvements,
                          elapsed_s=time.perf_counter() - t0, stopped_by_budget=stopped,
                          particle_steps=self._particle_steps, value_history=tuple(history),
                          warm_started=warm_start is not None)
        return PolicyGraph(best_layers, 0, 0, root_value=float(final_value),
                           root_action_values=best_root_values, stats=stats)

    # --------------------------------------------------------------- particles
    # seed streams and the random initial graph did not change: the current solver's are used
    _rng = _Current._rng
    _random_layers = _Current._random_layers
    _random_node = _Current._random_node

    def _prepare_particles(self, particles: Any) -> tuple[list, np.ndarray]:
        """Normalise the caller's belief to ``n_particles`` weighted states."""
        if (isinstance(particles, tuple) and len(particles) == 2
                and isinstance(particles[0], (list, tuple))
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
        if len(states) != self.n_particles:
            idx = _systematic_resample(weights, self.n_particles, self._rng(_STREAM_RESAMPLE))
            states = [states[i] for i in idx]
            weights = np.full(self.n_particles, 1.0 / self.n_particles)
        return states, weights

    def _step(self, states: list, action: Hashable, rng: np.random.Generator
              ) -> tuple[list, list, np.ndarray, np.ndarray]:
        """One model step for a group of particles sharing an action (vectorised when possible)."""
        n = len(states)
        self._particle_steps += n
        if self._step_batch is not None:
            ns, obs, rew, term = self._step_batch(states, action, rng)
            ns, obs = list(ns), list(obs)
            rew = np.asarray(rew, dtype=np.float64).reshape(-1)
            term = np.asarray(term, dtype=bool).reshape(-1)
            if not (len(ns) == len(obs) == rew.size == term.size == n):
                raise InputError(f"model.step_batch returned {len(ns)}/{len(obs)}/{rew.size}/{term.size} "
                                 f"results for {n} states")
            return ns, obs, rew, term
        ns, obs = [None] * n, [None] * n
        rew = np.empty(n, dtype=np.float64)
        term = np.empty(n, dtype=bool)
        step = self.model.step
        for i, s in enumerate(states):
            ns[i], obs[i], rew[i], term[i] = step(s, action, rng)
        return ns, obs, rew, term

    # ------------------------------------------------------------------ graphs
    def _warm_layers(self, graph: PolicyGraph, rng: np.random.Generator) -> tuple[tuple[PolicyNode, ...], ...]:
        """Shift a previous graph's remaining layers to the root and fit them to this planner.

        Actions no longer offered (action sets are recomputed per step) are replaced by random
        ones; layers are cut or padded with random nodes to ``width``; missing last layers are
        appended at random, for the backward pass to fill in.
        """
        old_layer, old_node = graph.position
        src = graph.layers
        allowed = set()
        for a in self.actions:
            try:
                allowed.add(a)
            except TypeError as exc:
                raise InputError(f"action {a!r} is not hashable") from exc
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
                action = nd.action if nd.action in allowed else self._random_node(rng, 0).action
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
    def _evaluate(self, layers, states: list, weights: np.ndarray, index: int
                  ) -> tuple[float, list[list[_Belief | None]]]:
        """Value of a graph averaged over ``EVAL_REPEATS`` forward passes on streams fixed by ``index``.

        Acceptance compares two such estimates; a forward pass costs about 1/(|A| width horizon / 2)
        of a backward pass, so repeating it is a cheap way to stop noise from rejecting real
        improvements (or accepting lucky ones). The beliefs returned are those of the first pass.
        """
        value, beliefs = self._forward(layers, states, weights, self._rng(_STREAM_EVAL, index, 0))
        for r in range(1, self.EVAL_REPEATS):
            value += self._forward(layers, states, weights, self._rng(_STREAM_EVAL, index, r))[0]
        return value / self.EVAL_REPEATS, beliefs

    def _forward(self, layers, states: list, weights: np.ndarray, rng: np.random.Generator
                 ) -> tuple[float, list[list[_Belief | None]]]:
        """Push the belief through the graph: its value estimate and the particles at every node."""
        beliefs: list[list[_Belief | None]] = [[None] * len(layer) for layer in layers]
        beliefs[0][0] = _Belief(list(states), weights.copy())
        value = 0.0
        for t, layer in enumerate(layers):
            disc = self.discount ** t
            last = t + 1 >= len(layers)
            if not last:
                nxt_states: list[list] = [[] for _ in layers[t + 1]]
                nxt_w: list[list[float]] = [[] for _ in layers[t + 1]]
            for n, node in enumerate(layer):
                b = beliefs[t][n]
                if b is None or not b.states:
                    continue
                ns, obs, rew, term = self._step(b.states, node.action, rng)
                value += disc * float(np.dot(b.weights, rew))
                if last:
                    continue
                keep = np.flatnonzero(~term).tolist()
                targets = _targets(node, [obs[i] for i in keep])
                w = b.weights.tolist()
                for i, j in zip(keep, targets):
                    nxt_states[j].append(ns[i])
                    nxt_w[j].append(w[i])
            if not last:
                for j in range(len(layers[t + 1])):
                    if nxt_states[j]:
                        beliefs[t + 1][j] = _Belief(nxt_states[j], np.asarray(nxt_w[j], dtype=np.float64))
        return value, beliefs

    def _fill_unreached(self, layers, beliefs: list[list[_Belief | None]], rng: np.random.Generator
                        ) -> list[list[_Belief | None]]:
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
            real = [n for n, b in enumerate(beliefs[t - 1]) if b is not None and b.states]
            anywhere = [n for n, b in enumerate(out[t - 1]) if b is not None and b.states]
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
                    own = rng.random() < 0.5
                    action = layers[t - 1][q].action if own else self.actions[int(rng.integers(n_act))]
                    ns, obs, _, term = self._step(src.states, action, rng)
                    alive = np.flatnonzero(~term)
                    if alive.size == 0:
                        continue
                    groups: dict[Hashable, list[int]] = {}
                    for i in alive.tolist():
                        groups.setdefault(_hashable(obs[i]), []).append(i)
                    members = list(groups.values())
                    mass = np.array([src.weights[m].sum() for m in members])
                    if mass.sum() <= 0:
                        mass = np.array([len(m) for m in members], dtype=np.float64)
                    chosen = members[int(rng.choice(len(members), p=mass / mass.sum()))]
                    w = src.weights[chosen]
                    w = w / w.sum() if w.sum() > 0 else np.full(len(chosen), 1.0 / len(chosen))
                    pick = _systematic_resample(w, k, rng)
                    out[t][n] = _Belief([ns[chosen[i]] for i in pick], np.full(k, 1.0 / k))
                    break
        return out

    def _backward(self, layers, beliefs, rng: np.random.Generator):
        """Re-choose actions and edges from the last layer to the root (lower layers first)."""
        new = list(layers)
        for t in range(len(layers) - 1, -1, -1):
            new[t] = self._improve_layer(tuple(new), t, beliefs, rng)
        return _merge_duplicates(tuple(new))

    def _improve_layer(self, layers, t: int, beliefs, rng: np.random.Generator) -> tuple[PolicyNode, ...]:
        """Best action and edges for every node of layer ``t`` given the (fixed) layers below.

        For node q with particles b and action a, the particles are stepped once; the ones that make
        observation o are rolled out through each candidate next node q' (one sample per particle and
        candidate), and o's edge goes to the q' with the highest weighted return. The value of a is
        its expected reward plus the discounted sum over o of these maxima.
        """
        nodes = layers[t]
        has_next = t + 1 < len(layers)
        n_next = len(layers[t + 1]) if has_next else 0
        jobs = []  # (node, action index, normalised weights, next states, obs, rewards, terminals)
        pool: list = []
        for n, node in enumerate(nodes):
            b = beliefs[t][n]
            if b is None or not b.states:
                continue
            tot = b.weights.sum()
            w = b.weights / tot if tot > 0 else np.full(len(b.states), 1.0 / len(b.states))
            for ai, a in enumerate(self.actions):
                ns, obs, rew, term = self._step(b.states, a, rng)
                alive = np.flatnonzero(~term)
                start = len(pool)
                if has_next:
                    pool.extend(ns[i] for i in alive)
                jobs.append((n, ai, w, obs, rew, alive, start))
        if has_next and pool:
            # Every candidate continuation is rolled out on the same random stream (common random
            # numbers), so edge choices compare sub-policies rather than sampling luck.
            crn = int(rng.integers(1 << 63))
            returns = np.stack([self._simulate(layers, t + 1, np.full(len(pool), c), pool,
                                               np.random.default_rng(crn)) for c in range(n_next)])
        else:
            returns = np.zeros((n_next, 0))

        options: dict[int, list[PolicyNode | None]] = {}
        qvals: dict[int, np.ndarray] = {}
        for n, ai, w, obs, rew, alive, start in jobs:
            q = float(np.dot(w, rew))
            edges: dict[Hashable, int] = {}
            default = nodes[n].default if has_next else 0
            if has_next and alive.size:
                codes: dict[Hashable, int] = {}
                g = np.asarray(_codes(codes, [obs[i] for i in alive.tolist()]), dtype=np.int64)
                wa = w[alive]
                r = returns[:, start:start + alive.size]
                sums = np.stack([np.bincount(g, weights=wa * r[c], minlength=len(codes))
                                 for c in range(n_next)])  # (n_next, n_obs)
                choice = np.argmax(sums, axis=0)
                q += self.discount * float(sums[choice, np.arange(len(codes))].sum())
                edges = {o: int(choice[k]) for o, k in codes.items()}
                default = int(np.argmax(sums.sum(axis=1)))
            qvals.setdefault(n, np.full(len(self.actions), -np.inf))[ai] = q
            options.setdefault(n, [None] * len(self.actions))[ai] = PolicyNode(
                action=self.actions[ai], edges=edges, default=default)
        out = []
        for n, node in enumerate(nodes):
            if n not in options:
                out.append(node)
                continue
            qs = qvals[n]
            top = float(qs.max())
            tied = np.flatnonzero(qs >= top - 1e-9 * max(1.0, abs(top)))
            # Exact ties (typically: nothing within reach pays yet) are broken at random, so that
            # sparse-reward problems do not freeze into "first action everywhere".
            pick = int(tied[0]) if tied.size == 1 else int(tied[rng.integers(tied.size)])
            nd, q = options[n][pick], top
            av = {a: float(v) for a, v in zip(self.actions, qs)}
            out.append(PolicyNode(action=nd.action, edges=nd.edges, default=nd.default, value=q,
                                  action_values=av))
        return tuple(out)

    def _simulate(self, layers, t0: int, start_nodes: np.ndarray, states: list,
                  rng: np.random.Generator) -> np.ndarray:
        """Discounted return (relative to layer ``t0``) of each state following the graph from its node.

        All trajectories advance layer by layer together, one model call per node and layer, so a
        vectorised ``step_batch`` sees large batches.
        """
        values = np.zeros(len(states), dtype=np.float64)
        idx = np.arange(len(states))
        nodes = np.asarray(start_nodes, dtype=np.int64)
        cur = states
        for t in range(t0, len(layers)):
            if idx.size == 0:
                break
            disc = self.discount ** (t - t0)
            last = t + 1 >= len(layers)
            nxt_idx, nxt_nodes, nxt_states = [], [], []
            order = np.argsort(nodes, kind="stable")
            bounds = np.searchsorted(nodes[order], np.arange(len(layers[t]) + 1))
            for n, node in enumerate(layers[t]):
                sel = order[bounds[n]:bounds[n + 1]]
                if sel.size == 0:
                    continue
                ns, obs, rew, term = self._step([cur[i] for i in sel.tolist()], node.action, rng)
                values[idx[sel]] += disc * rew
                if last:
                    continue
                keep = np.flatnonzero(~term)
                kl = keep.tolist()
                nxt_idx.append(idx[sel[keep]])
                nxt_nodes.append(np.asarray(_targets(node, [obs[i] for i in kl]), dtype=np.int64))
                nxt_states.extend([ns[i] for i in kl])
            if last or not nxt_idx:
                break
            idx = np.concatenate(nxt_idx)
            nodes = np.concatenate(nxt_nodes)
            cur = nxt_states
        return values


def _targets(node: PolicyNode, observations: list) -> list[int]:
    """Next-layer node of each observation: its edge, or the default edge when it has none."""
    get, default = node.edges.get, node.default
    try:
        return [get(o, default) for o in observations]
    except TypeError as exc:
        raise InputError(f"observations from the model must be hashable: {exc}") from exc


def _codes(codes: dict, observations: list) -> list[int]:
    """Dense integer code of each observation, extending ``codes`` in order of first appearance."""
    setdefault = codes.setdefault
    try:
        return [setdefault(o, len(codes)) for o in observations]
    except TypeError as exc:
        raise InputError(f"observations from the model must be hashable: {exc}") from exc


def _hashable(obs: Hashable) -> Hashable:
    try:
        hash(obs)
    except TypeError as exc:
        raise InputError(f"observation {obs!r} from the model is not hashable") from exc
    return obs


# --------------------------------------------------------------------------- the previous model step
from objcomp_replay.planning.problems.rocksample import MOVES as _MOVES  # noqa: E402
from objcomp_replay.planning.problems.rocksample import RockSample as _RockSample  # noqa: E402

_OBS_ARRAY = np.array(("none", "good", "bad"), dtype=object)


class OldRockSample(_RockSample):
    """RockSample with its previous list-based numpy ``step_batch`` and no array protocol."""

    states_array = None  # the solver's array protocol did not exist
    step_array = None

    def step_batch(self, states: list[int], action: str, rng: np.random.Generator
                   ) -> tuple[list[int], list[str], np.ndarray, np.ndarray]:
        s = np.asarray(states, dtype=np.int64).reshape(-1)
        n = s.size
        u = rng.random(n)
        c = self.config
        rest, x = np.divmod(s, c.size + 1)
        mask, y = np.divmod(rest, c.size)
        rew = np.zeros(n)
        term = np.zeros(n, dtype=bool)
        obs_code = np.zeros(n, dtype=np.int64)
        if action in _MOVES:
            dx, dy = _MOVES[action]
            term = x + dx >= c.size
            nx = np.where(term, c.size, np.clip(x + dx, 0, c.size - 1))
            ny = np.where(term, y, np.clip(y + dy, 0, c.size - 1))
            rew = np.where(term, c.exit_reward, 0.0)
            nxt = (mask * c.size + ny) * (c.size + 1) + nx
        elif action == "sample":
            on = (x < c.size) & (y < c.size)
            rock = np.full(n, -1)
            rock[on] = self._rock_grid[x[on], y[on]]
            good = (rock >= 0) & (((mask >> np.maximum(rock, 0)) & 1) == 1)
            rew = np.where(good, c.good_sample_reward, c.bad_sample_reward)
            nmask = np.where(good, mask & ~(np.int64(1) << np.maximum(rock, 0)), mask)
            nxt = (nmask * c.size + y) * (c.size + 1) + x
        else:
            rock = self._check_index(action)
            rx, ry = self._rock_xy[rock]
            acc = 0.5 * (1.0 + 2.0 ** (-np.hypot(x - rx, y - ry) / c.half_efficiency_distance))
            good = ((mask >> rock) & 1) == 1
            obs_code = np.where(good == (u < acc), 1, 2)
            nxt = s
        return (nxt.tolist(), _OBS_ARRAY[obs_code].tolist(),
                rew.astype(np.float64), term)

