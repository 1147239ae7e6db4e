"""RockSample(n, k) written as a new user would, against PPGI's documented protocol only.

Independent of the project's compiled model (``objcomp_replay.planning.problems.rocksample``):
``actions()``, ``step(state, action, rng)`` and a numpy ``step_batch``; no array protocol, no
``leaf_value``, no rollout policy -- nothing but the problem. States are tuples
``(x, y, good_mask)`` (bit i set while rock i is good; x = n once the rover has left east).

Rules (Smith & Simmons 2004, as pomdp-py's RockSample reads them): moves into a wall other than
east leave the rover in place; driving east off the grid pays 10 and ends the episode; sampling a
good rock pays 10 and makes it bad, sampling a bad rock or no rock costs 10; checking rock i
reports its quality correctly with probability ``(1 + 2**(-d / 20)) / 2`` at distance d.

Also here: the instances (the standard RockSample(7, 8) and a seeded RockSample(11, 11)) and the
exact belief an agent keeps outside the solver (one probability per rock, Bayes on every check).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MOVES = {"north": (0, 1), "south": (0, -1), "east": (1, 0), "west": (-1, 0)}


@dataclass(frozen=True)
class Instance:
    size: int
    rocks: tuple[tuple[int, int], ...]
    start: tuple[int, int]


# The standard layouts: RockSample(7, 8) as POMCP and DESPOT use it; RockSample(11, 11) as in
# Smith & Simmons 2004 / the DESPOT papers (start (0, 5)).
RS_7_8 = Instance(7, ((2, 0), (0, 1), (3, 1), (6, 3), (2, 4), (3, 4), (5, 5), (1, 6)), (0, 3))
RS_11_11 = Instance(11, ((0, 3), (0, 7), (1, 8), (2, 4), (3, 3), (3, 8), (4, 3), (5, 8), (6, 1),
                         (9, 3), (9, 9)), (0, 5))


class PlainRockSample:
    """The generative model: tuples in, tuples out, one uniform per state and step."""

    def __init__(self, inst: Instance) -> None:
        self.inst = inst
        self.n = inst.size
        self.k = len(inst.rocks)
        self._actions = tuple(MOVES) + ("sample",) + tuple(f"check-{i}" for i in range(self.k))
        self._rx = np.array([r[0] for r in inst.rocks])
        self._ry = np.array([r[1] for r in inst.rocks])
        self._grid = {r: i for i, r in enumerate(inst.rocks)}

    def actions(self) -> tuple[str, ...]:
        return self._actions

    def initial_particles(self, m: int, rng: np.random.Generator) -> list[tuple[int, int, int]]:
        masks = rng.integers(0, 1 << self.k, size=m)
        return [(self.inst.start[0], self.inst.start[1], int(v)) for v in masks]

    def accuracy(self, x: int, y: int, rock: int) -> float:
        d = float(np.hypot(x - self._rx[rock], y - self._ry[rock]))
        return 0.5 * (1.0 + 2.0 ** (-d / 20.0))

    def step(self, state, action, rng):
        u = rng.random()
        x, y, mask = state
        if action in MOVES:
            dx, dy = MOVES[action]
            if x + dx >= self.n:
                return (self.n, y, mask), "none", 10.0, True
            return (min(max(x + dx, 0), self.n - 1), min(max(y + dy, 0), self.n - 1), mask), "none", 0.0, False
        if action == "sample":
            rock = self._grid.get((x, y))
            if rock is None or not (mask >> rock) & 1:
                return state, "none", -10.0, False
            return (x, y, mask & ~(1 << rock)), "none", 10.0, False
        rock = int(action[6:])
        good = (mask >> rock) & 1
        correct = u < self.accuracy(x, y, rock)
        return state, ("good" if bool(good) == correct else "bad"), 0.0, False

    def step_batch(self, states, action, rng):
        s = np.asarray(states, dtype=np.int64).reshape(-1, 3)
        u = rng.random(s.shape[0])
        x, y, mask = s[:, 0], s[:, 1], s[:, 2]
        m = s.shape[0]
        rew = np.zeros(m)
        term = np.zeros(m, bool)
        obs = np.full(m, "none", dtype=object)
        if action in MOVES:
            dx, dy = MOVES[action]
            term = x + dx >= self.n
            nx = np.where(term, self.n, np.clip(x + dx, 0, self.n - 1))
            ny = np.clip(y + dy, 0, self.n - 1)
            rew = np.where(term, 10.0, 0.0)
            out = np.stack([nx, ny, mask], axis=1)
        elif action == "sample":
            rock = np.full(m, -1)
            for i, (rx, ry) in enumerate(self.inst.rocks):
                rock[(x == rx) & (y == ry)] = i
            good = (rock >= 0) & (((mask >> np.maximum(rock, 0)) & 1) == 1)
            rew = np.where(good, 10.0, -10.0)
            out = np.stack([x, y, np.where(good, mask & ~(1 << np.maximum(rock, 0)), mask)], axis=1)
        else:
            rock = int(action[6:])
            d = np.hypot(x - self._rx[rock], y - self._ry[rock])
            correct = u < 0.5 * (1.0 + 2.0 ** (-d / 20.0))
            good = ((mask >> rock) & 1) == 1
            obs = np.where(good == correct, "good", "bad").astype(object)
            out = s
        return [tuple(r) for r in out.tolist()], obs.tolist(), rew, term


class ExactBelief:
    """P(rock i good) per rock and the known cell: exact for RockSample (rocks independent, a
    check informs its own rock only, a sample makes the rock bad)."""

    def __init__(self, model: PlainRockSample) -> None:
        self.m = model
        self.x, self.y = model.inst.start
        self.p = np.full(model.k, 0.5)

    def particles(self, n: int, rng: np.random.Generator) -> list[tuple[int, int, int]]:
        good = rng.random((n, self.m.k)) < self.p[None, :]
        masks = (good * (1 << np.arange(self.m.k))).sum(axis=1)
        return [(self.x, self.y, int(v)) for v in masks]

    def update(self, action: str, obs: str) -> None:
        if action in MOVES:
            dx, dy = MOVES[action]
            self.x = min(max(self.x + dx, 0), self.m.n - 1)
            self.y = min(max(self.y + dy, 0), self.m.n - 1)
        elif action == "sample":
            rock = self.m._grid.get((self.x, self.y))
            if rock is not None:
                self.p[rock] = 0.0
        else:
            rock = int(action[6:])
            eta = self.m.accuracy(self.x, self.y, rock)
            p = self.p[rock]
            lg, lb = (eta, 1 - eta) if obs == "good" else (1 - eta, eta)
            z = p * lg + (1 - p) * lb
            self.p[rock] = p * lg / z if z > 0 else p
