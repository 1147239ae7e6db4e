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
"""

from __future__ import annotations

import time
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from objcomp_replay.errors import InputError
from objcomp_replay.planning.ppgi.code_table import CodeTable


class OutOfTime(Exception):
    """Raised by a step when the plan's deadline has passed (the running pass is discarded)."""


def object_array(items: Sequence[Any]) -> np.ndarray:
    """A 1-D object array holding ``items`` as they are (tuples are not unpacked into a 2-D array)."""
    return np.fromiter(items, dtype=object, count=len(items))


class Simulator:
    """Array steps of a generative model, observation interning and the particle-step count.

    ``codes`` are dense ints (0, 1, ...) in order of first appearance within one plan, so they index
    edge tables directly; ``keys[code]`` is the public (hashable) observation.
    """

    def __init__(self, model: Any, actions: Sequence[Hashable]) -> None:
        self.model = model
        self.actions = tuple(actions)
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

    def leaf(self, S: np.ndarray, discount: float) -> np.ndarray | None:
        """The model's estimate of the discounted return from each state of ``S`` on, after the
        plan's last layer (``leaf_value``), or None when the model has none (the plan then values
        nothing beyond its horizon)."""
        leaf = getattr(self.model, "leaf_value", None)
        if not callable(leaf):
            return None
        v = np.asarray(leaf(S, discount), dtype=np.float64).reshape(-1)
        if v.size != S.shape[0] or not np.all(np.isfinite(v)):
            raise InputError(f"model.leaf_value returned {v.size} values (finite?) for {S.shape[0]} states")
        return v

    # ------------------------------------------------------------------- steps
    def step(self, S: np.ndarray, acts: np.ndarray, rng: np.random.Generator
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step particle i with action index ``acts[i]``: (next states, obs codes, rewards, terminals).

        One model call per distinct action, in increasing action index, each on the particles of
        that action in their order here, so the random stream is a function of the inputs only.
        """
        n = int(acts.size)
        if n == 0:
            return S[:0], np.zeros(0, np.int64), np.zeros(0), np.zeros(0, bool)
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise OutOfTime
        if self.array:  # the model takes per-particle actions: one call, no grouping
            self.particle_steps += n
            ns, obs, rew, term = self.model.step_array(S, acts, rng)
            return self._checked(np.asarray(ns), self._codes_of_model(np.asarray(obs, np.int64).reshape(-1), acts),
                                 rew, term, n)
        first = int(acts[0])
        if np.all(acts == first):  # the common case: the whole group takes one action
            return self._step_group(S, first, rng)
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
            if g and self.deadline is not None and time.perf_counter() > self.deadline:
                raise OutOfTime
            ns, c, r, t = self._step_group(S[sel], int(sa[bounds[g]]), rng)
            NS[sel], codes[sel], rew[sel], term[sel] = ns, c, r, t
        return NS, codes, rew, term

    def _step_group(self, S: np.ndarray, ai: int, rng: np.random.Generator
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        n = S.shape[0]
        self.particle_steps += n
        action = self.actions[ai]
        if self._batch is not None:
            ns, obs, rew, term = self._batch(list(S), action, rng)
            if not (len(ns) == len(obs) == n):
                raise InputError(f"model.step_batch returned {len(ns)}/{len(obs)} states/observations "
                                 f"for {n} states")
            ns = object_array(list(ns))
            codes = self._codes_of(obs)
        else:
            step = self.model.step
            out = [step(s, action, rng) for s in S]
            ns = object_array([o[0] for o in out])
            codes = self._codes_of([o[1] for o in out])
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
