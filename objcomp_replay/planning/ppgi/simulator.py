"""The model as the solver sees it: particles in one array, observations as dense int codes.

PPGI's cost is model steps; what made it slow was the Python around each step (per node, per
action, per candidate, per particle). Here every step the solver asks for is one call on an array
of particles with per-particle actions: the particles are grouped by action (one model call per
distinct action), and observations come back as int codes of one table per plan, so routing
particles along edges is array indexing instead of dictionary look-ups per particle.

Three model paths, fastest first (results are identical whenever the model's paths draw the same
random numbers, as the problems in ``planning.problems`` do):

* ``states_array(states) -> ndarray``, ``step_array(S, actions, rng) -> (S', obs_codes, rewards,
  terminals)`` with ``actions`` an int array of per-particle indices into ``actions()``, and
  ``observation(code) -> Hashable``: particles stay one numpy array (first axis = particles), a
  whole layer of a pass is one model call whatever its actions, and observations are the model's
  own int codes, turned into public observations only once per distinct code;
* ``step_batch(states, action, rng)``: lists in and out, observations interned per particle;
* ``step(state, action, rng)``: one call per particle.

Every model call is timed (``CallClock``): a plan on a time budget sizes its passes from these
timings, and a deadline is checked before every call: a call that the timings so far predict to
end after the deadline is not started, so a pass outlives the budget only by a call's
misprediction (a machine that slows down mid-plan), not by a whole call.
"""

from __future__ import annotations

import math
import time
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from objcomp_replay.errors import InputError
from objcomp_replay.planning.ppgi.code_table import CodeTable


# states per model call of the grouped paths (step_batch / step) while a deadline is set
_CHUNK = 1024
# timed calls before a call's cost is predicted from them (CallClock's fit needs a few): until
# then only a passed deadline stops a call
_PREDICT_AFTER = 3
# states between two looks at the clock in the Python loops over states (leaf memo look-ups)
_LOOKUP_CHUNK = 4096


class OutOfTime(Exception):
    """Raised by a step when the plan's deadline has passed (the running pass is discarded)."""


def object_array(items: Sequence[Any]) -> np.ndarray:
    """A 1-D object array holding ``items`` as they are (tuples are not unpacked into a 2-D array)."""
    return np.fromiter(items, dtype=object, count=len(items))


class CallClock:
    """Least-squares fit of a model call's wall time as ``per_call + per_step * n`` (n = states).

    The budget planner predicts a pass from it: a model with a costly call (a network round trip, a
    Python loop around a compiled kernel) and one with a costly state step shrink differently when
    a pass is sized to fit (fewer particles save the steps, never the calls).
    """

    def __init__(self) -> None:
        self.calls = 0
        self._n = self._t = self._nn = self._nt = 0.0
        self._min = (math.inf, 0)  # (seconds, states) of the quickest call

    def add(self, n: int, seconds: float) -> None:
        self.calls += 1
        if seconds < self._min[0]:
            self._min = (seconds, n)
        self._n += n
        self._t += seconds
        self._nn += float(n) * n
        self._nt += n * seconds

    def coefficients(self) -> tuple[float, float]:
        """(seconds per call, seconds per state step), both >= 0."""
        if self.calls == 0:
            return 0.0, 0.0
        k, sn, st = float(self.calls), self._n, self._t
        det = k * self._nn - sn * sn
        if det > 1e-12 * max(1.0, k * self._nn):
            per_step = (k * self._nt - sn * st) / det
            per_call = (st - per_step * sn) / k
            if per_step >= 0.0 and per_call >= 0.0:
                return per_call, per_step
        # Degenerate (calls of alike sizes) or a negative coefficient: the quickest call is taken
        # as what any call costs beyond its states (a loaded machine's wake-up latency, say).
        per_call = self._min[0] if math.isfinite(self._min[0]) else 0.0
        return per_call, max(0.0, st - k * per_call) / max(sn, 1.0)


class Simulator:
    """Array steps of a generative model, observation interning and the particle-step count.

    ``codes`` are dense ints (0, 1, ...) in order of first appearance within one plan, so they index
    edge tables directly; ``keys[code]`` is the public (hashable) observation.
    """

    def __init__(self, model: Any, actions: Sequence[Hashable], rollout_depth: int = 0) -> None:
        self.model = model
        self.actions = tuple(actions)
        self.clock = CallClock()
        self.leaf_kind = leaf_kind(model, rollout_depth)
        self.rollout_depth = int(rollout_depth) if self.leaf_kind == "rollout" else 0
        policy = getattr(model, "rollout_action", None)
        self._policy = policy if callable(policy) else None
        self._action_index = {a: i for i, a in enumerate(self.actions)}
        self._leaf_memo: dict[Hashable, float] = {}  # rollout value of every state met (one plan)
        self.array = all(callable(getattr(model, m, None))
                         for m in ("states_array", "step_array", "observation"))
        batch = getattr(model, "step_batch", None)
        self._batch = batch if callable(batch) else None
        self.intern: dict[Hashable, int] = {}
        self.keys: list[Hashable] = []
        self.particle_steps = 0
        self._model_codes = CodeTable()  # model code -> solver code (array path)
        self.deadline: float | None = None  # perf_counter time after which a step raises OutOfTime

    # ------------------------------------------------------------------ states
    def states(self, particles: Sequence[Any]) -> np.ndarray:
        """The caller's particles as the solver's particle array."""
        if self.array:
            S = np.asarray(self.model.states_array(list(particles)))
            if S.ndim == 0 or S.shape[0] != len(particles):
                raise InputError(f"model.states_array returned shape {S.shape} for {len(particles)} states")
            return S
        return object_array(list(particles))

    def code(self, observation: Hashable) -> int:
        """The solver code of a public observation (interned on first sight)."""
        try:
            c = self.intern.get(observation)
        except TypeError as exc:
            raise InputError(f"observation {observation!r} is not hashable") from exc
        if c is None:
            c = self.intern[observation] = len(self.keys)
            self.keys.append(observation)
        return c

    def leaf(self, S: np.ndarray, discount: float, rng: np.random.Generator) -> np.ndarray | None:
        """An estimate of the discounted return from each state of ``S`` on, after the plan's last
        layer: the model's ``leaf_value`` when it has one, else the generic rollout estimate
        (``rollout_values``), or None when there is none (the model declares
        ``horizon_covers_task``, or the rollout depth is 0: nothing beyond the horizon counts)."""
        if self.leaf_kind == "model":
            v = np.asarray(self.model.leaf_value(S, discount), dtype=np.float64).reshape(-1)
            if v.size != S.shape[0] or not np.all(np.isfinite(v)):
                raise InputError(f"model.leaf_value returned {v.size} values (finite?) for {S.shape[0]} states")
            return v
        if self.leaf_kind == "rollout":
            return self.rollout_values(S, discount, rng)
        return None

    def rollout_values(self, S: np.ndarray, discount: float, rng: np.random.Generator) -> np.ndarray:
        """Discounted return of ``rollout_depth`` steps of the default policy from each state: the
        model's ``rollout_action(states, rng)`` when it names one, else uniformly random actions.

        Why a rollout: a plan whose horizon is shorter than the task otherwise values nothing past
        its last layer (a goal seven moves away is invisible to a five-layer plan). Uniform
        rollouts are the domain-free estimate POMCP uses; they under-estimate (a random policy is
        poor) but rank states by how close the rewards are, which is what a plan's last layer needs.

        One rollout per *distinct* state per plan: the value is kept (``_leaf_memo``) and re-used
        whenever the state recurs -- a plan meets the same last-layer states in every pass, and the
        leaf would otherwise multiply the cost of a pass by about ``rollout_depth``. States that
        cannot be keys (unhashable objects) get a fresh rollout every time.
        """
        keys = _state_keys(S, self.deadline)
        if keys is None:
            return self._rollouts(S, discount, rng)
        memo = self._leaf_memo
        out = np.empty(len(keys), np.float64)
        todo: dict[Hashable, int] = {}
        first: list[int] = []
        for i, k in enumerate(keys):
            if not i % _LOOKUP_CHUNK and i and self.deadline is not None and time.perf_counter() > self.deadline:
                raise OutOfTime  # Python work per state: the clock is checked as it goes
            v = memo.get(k)
            if v is None:
                if k not in todo:
                    todo[k] = len(first)
                    first.append(i)
                out[i] = np.nan
            else:
                out[i] = v
        if first:
            vals = self._rollouts(S[np.asarray(first, np.int64)], discount, rng)
            for k, j in todo.items():
                memo[k] = float(vals[j])
            miss = np.flatnonzero(np.isnan(out))
            out[miss] = [memo[keys[i]] for i in miss.tolist()]
        return out

    def _rollouts(self, S: np.ndarray, discount: float, rng: np.random.Generator) -> np.ndarray:
        """One rollout per state of ``S``; all advance together (one model call per distinct action
        and step, through the same paths as every other step; observations are not interned)."""
        m = S.shape[0]
        values = np.zeros(m, np.float64)
        idx = np.arange(m)
        g = 1.0
        A = len(self.actions)
        for _ in range(self.rollout_depth):
            if idx.size == 0:
                break
            if self._policy is not None:
                chosen = list(self._policy(S, rng))
                if len(chosen) != S.shape[0]:
                    raise InputError(f"model.rollout_action returned {len(chosen)} actions for {S.shape[0]} states")
                try:
                    acts = np.fromiter((self._action_index[a] for a in chosen), np.int64, len(chosen))
                except (KeyError, TypeError) as exc:
                    raise InputError(f"model.rollout_action returned an action not in actions(): {exc}") from exc
            else:
                acts = np.asarray(rng.integers(A, size=S.shape[0]), dtype=np.int64)
            S, _, rew, term = self.step(S, acts, rng, intern=False)
            values[idx] += g * rew
            g *= discount
            if term.any():
                keep = ~term
                S, idx = S[keep], idx[keep]
        return values

    # ------------------------------------------------------------------- steps
    def _check_time(self, n: int) -> None:
        """Raise OutOfTime when a model call on ``n`` states, priced by the calls timed so far,
        would end after the deadline (plainly: when the deadline has passed, before any timing)."""
        if self.deadline is None:
            return
        now = time.perf_counter()
        if now > self.deadline:
            raise OutOfTime
        if self.clock.calls >= _PREDICT_AFTER:
            per_call, per_step = self.clock.coefficients()
            if now + per_call + per_step * n > self.deadline:
                raise OutOfTime

    def step(self, S: np.ndarray, acts: np.ndarray, rng: np.random.Generator, intern: bool = True
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step particle i with action index ``acts[i]``: (next states, obs codes, rewards, terminals).

        One model call per distinct action, in increasing action index, each on the particles of
        that action in their order here, so the random stream is a function of the inputs only.
        ``intern=False`` (rollouts, whose observations no edge uses) returns codes of -1.
        """
        n = int(acts.size)
        if n == 0:
            return S[:0], np.zeros(0, np.int64), np.zeros(0), np.zeros(0, bool)
        if self.array:  # the model takes per-particle actions: one call, no grouping
            self._check_time(n)
            self.particle_steps += n
            t_call = time.perf_counter()
            ns, obs, rew, term = self.model.step_array(S, acts, rng)
            self.clock.add(n, time.perf_counter() - t_call)
            obs = np.asarray(obs, np.int64).reshape(-1)
            codes = self._codes_of_model(obs, acts) if intern else np.full(obs.size, -1, np.int64)
            return self._checked(np.asarray(ns), codes, rew, term, n)
        first = int(acts[0])
        if np.all(acts == first):  # the common case: the whole group takes one action
            return self._step_group(S, first, rng, intern)
        order = np.argsort(acts, kind="stable")
        sa = acts[order]
        cuts = np.flatnonzero(sa[1:] != sa[:-1]) + 1
        bounds = np.concatenate(([0], cuts, [n]))
        NS = np.empty((n,) + S.shape[1:], dtype=S.dtype)
        codes = np.empty(n, np.int64)
        rew = np.empty(n, np.float64)
        term = np.empty(n, bool)
        for g in range(bounds.size - 1):
            sel = order[bounds[g]:bounds[g + 1]]
            ns, c, r, t = self._step_group(S[sel], int(sa[bounds[g]]), rng, intern)
            NS[sel], codes[sel], rew[sel], term[sel] = ns, c, r, t
        return NS, codes, rew, term

    def _step_group(self, S: np.ndarray, ai: int, rng: np.random.Generator, intern: bool = True
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n = S.shape[0]
        if self.deadline is not None and n > _CHUNK:
            # Under a deadline a large group is stepped in chunks, the clock checked between them,
            # so one call never outlasts the budget by much (a pass's rollouts step 10^5 states of
            # one action at once). Same numbers for models whose step_batch draws state by state
            # in order, as every problem here does: Generator draws of n1 then n2 equal one of n1 + n2.
            parts = []
            for lo in range(0, n, _CHUNK):
                parts.append(self._step_group(S[lo:lo + _CHUNK], ai, rng, intern))
            return (np.concatenate([q[0] for q in parts]), np.concatenate([q[1] for q in parts]),
                    np.concatenate([q[2] for q in parts]), np.concatenate([q[3] for q in parts]))
        self._check_time(n)  # before every call (each chunk of a large group is one)
        self.particle_steps += n
        action = self.actions[ai]
        t = time.perf_counter()
        if self._batch is not None:
            ns, obs, rew, term = self._batch(list(S), action, rng)
            self.clock.add(n, time.perf_counter() - t)
            if not (len(ns) == len(obs) == n):
                raise InputError(f"model.step_batch returned {len(ns)}/{len(obs)} states/observations "
                                 f"for {n} states")
            ns = object_array(list(ns))
            codes = self._codes_of(obs) if intern else np.full(n, -1, np.int64)
        else:
            step = self.model.step
            out = [step(s, action, rng) for s in S]
            self.clock.add(n, time.perf_counter() - t)
            ns = object_array([o[0] for o in out])
            codes = self._codes_of([o[1] for o in out]) if intern else np.full(n, -1, np.int64)
            rew = [o[2] for o in out]
            term = [o[3] for o in out]
        return self._checked(ns, codes, rew, term, n)

    @staticmethod
    def _checked(ns: np.ndarray, codes: np.ndarray, rew: Any, term: Any, n: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        rew = np.asarray(rew, dtype=np.float64).reshape(-1)
        term = np.asarray(term, dtype=bool).reshape(-1)
        if not (ns.shape[0] == codes.size == rew.size == term.size == n):
            raise InputError(f"model step returned {ns.shape[0]}/{codes.size}/{rew.size}/{term.size} "
                             f"results for {n} states")
        return ns, codes, rew, term

    def _codes_of(self, observations: Sequence[Hashable]) -> np.ndarray:
        intern = self.intern
        out = np.empty(len(observations), np.int64)
        try:
            for i, o in enumerate(observations):
                c = intern.get(o)
                if c is None:
                    c = intern[o] = len(self.keys)
                    self.keys.append(o)
                out[i] = c
        except TypeError as exc:
            raise InputError(f"observations from the model must be hashable: {exc}") from exc
        return out

    def _codes_of_model(self, obs: np.ndarray, acts: np.ndarray) -> np.ndarray:
        """Solver codes of the model's int observation codes (a public observation per new code).

        New codes are numbered in order of first appearance *in action-group order* (rows by
        increasing action index, array order within an action) -- the order in which the grouped
        paths (``step_batch``, ``step``) meet them -- so the plan depends neither on how the model
        numbers its observations nor on which path stepped the particles: the numbering orders
        the distinct observations the solver samples from (``_fill_unreached``).
        """
        if obs.size == 0:
            return obs
        out, misses = self._model_codes.lookup(obs)
        if misses:
            miss = np.flatnonzero(out < 0)
            new = _in_first_appearance(obs[miss[_group_order(acts[miss])]])
            self._model_codes.insert(new, [self.code(self.model.observation(m)) for m in new])
            out[miss] = self._model_codes.lookup(obs[miss])[0]
        return out


def _state_keys(S: np.ndarray, deadline: float | None = None) -> list[Hashable] | None:
    """Hashable keys of a particle array's states (row bytes for array states), None if the
    states cannot be keys. Raises OutOfTime between chunks once ``deadline`` has passed."""
    if S.dtype != object:
        if S.ndim == 1:
            values: list[Hashable] = S.tolist()
            return values
        flat = np.ascontiguousarray(S).reshape(S.shape[0], -1)
        return [r.tobytes() for r in flat]
    keys: list[Hashable] = S.tolist()
    try:
        for i, k in enumerate(keys):
            if not i % _LOOKUP_CHUNK and i and deadline is not None and time.perf_counter() > deadline:
                raise OutOfTime
            hash(k)
    except TypeError:
        return None
    return keys


def leaf_kind(model: Any, rollout_depth: int) -> str:
    """Where a plan's values past its horizon come from: ``"model"`` (the model's ``leaf_value``,
    which always wins), ``"none"`` (the model declares ``horizon_covers_task = True``, or rollouts
    are off) or ``"rollout"`` (the generic estimate, ``Simulator.rollout_values``)."""
    if callable(getattr(model, "leaf_value", None)):
        return "model"
    if bool(getattr(model, "horizon_covers_task", False)) or int(rollout_depth) <= 0:
        return "none"
    return "rollout"


def _group_order(acts: np.ndarray) -> np.ndarray:
    """Row order by increasing action index, array order within an action (a stable sort; int16
    keys when they fit, which numpy sorts by radix)."""
    a = np.asarray(acts)
    if a.size and int(a.min()) >= 0 and int(a.max()) < 1 << 15:
        a = a.astype(np.int16)
    return np.argsort(a, kind="stable")


def unique_inverse(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(values, return_inverse=True)`` for int arrays, by hashing: the solver calls it
    on every layer of every pass with 10^5 keys, where the sort of ``np.unique`` was a fifth of a
    manipulation plan; the sort here is of the distinct keys only."""
    inv_any, uniq = pd.factorize(values)
    inv: np.ndarray = np.asarray(inv_any, dtype=np.int64)
    order = np.argsort(uniq)
    rank = np.empty(order.size, dtype=np.int64)
    rank[order] = np.arange(order.size)
    return np.asarray(uniq)[order], rank[inv]


def _in_first_appearance(values: np.ndarray) -> list[int]:
    """The distinct values of an int array in the order they first appear."""
    return [int(v) for v in pd.unique(values)]
