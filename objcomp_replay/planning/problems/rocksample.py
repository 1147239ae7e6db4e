"""RockSample(n, k) (Smith & Simmons 2004): information gathering versus travel.

A rover on an n x n grid knows its position and the positions of k rocks, but not which rocks are
good. Sampling a good rock pays 10 (the rock turns bad), a bad one costs 10; a long-range check of
rock i reports good/bad correctly with probability ``(1 + 2**(-d / d0)) / 2`` at distance d;
driving east off the grid ends the episode with 10. It is a standard benchmark of particle POMDP
solvers because the value of a check depends on what the rover will do afterwards.

Reading taken where the original leaves freedom: driving into any other wall leaves the rover where
it is (reward 0); sampling where there is no rock costs like a bad rock. A state is one int
encoding ``(x, y, good_mask)`` (bit i of ``good_mask`` set while rock i is good; x = size once the
rover has left): ints make the vectorised ``step_batch`` cheap. ``encode``/``decode`` convert.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from objcomp_replay.errors import InputError
from objcomp_replay.planning.ppgi.uniforms import UniformBuffer

MOVES = {"north": (0, 1), "south": (0, -1), "east": (1, 0), "west": (-1, 0)}
OBSERVATIONS = ("none", "good", "bad")
_OBS_ARRAY = np.array(OBSERVATIONS, dtype=object)
_MOVE_INDEX = {m: i for i, m in enumerate(MOVES)}
_MOVE_DXDY = np.array(list(MOVES.values()), dtype=np.int64)


@dataclass(frozen=True)
class RockSampleConfig:
    """Grid size, rock positions (x, y), start cell and rewards."""

    size: int = 4
    rocks: tuple[tuple[int, int], ...] = ((1, 0), (3, 1), (0, 2), (2, 3))
    start: tuple[int, int] = (0, 1)
    half_efficiency_distance: float = 20.0
    exit_reward: float = 10.0
    good_sample_reward: float = 10.0
    bad_sample_reward: float = -10.0


class RockSample:
    """Generative RockSample model; every step draws exactly one uniform (check noise)."""

    def __init__(self, config: RockSampleConfig | None = None) -> None:
        c = config or RockSampleConfig()
        if c.size < 1 or not c.rocks or len(c.rocks) > 62:
            raise InputError("RockSample needs size >= 1 and 1..62 rocks")
        cells = [tuple(r) for r in c.rocks]
        if len(set(cells)) != len(cells) or any(not (0 <= x < c.size and 0 <= y < c.size) for x, y in cells):
            raise InputError(f"rock positions {c.rocks} must be distinct cells of the {c.size}x{c.size} grid")
        if not (0 <= c.start[0] < c.size and 0 <= c.start[1] < c.size):
            raise InputError(f"start {c.start} is off the grid")
        self.config = c
        self._actions = tuple(MOVES) + ("sample",) + tuple(f"check-{i}" for i in range(len(cells)))
        self._rock_xy = np.array(cells, dtype=np.int64)
        self._rock_at = {xy: i for i, xy in enumerate(cells)}
        grid = np.full((c.size, c.size), -1, dtype=np.int64)
        for i, (x, y) in enumerate(cells):
            grid[x, y] = i
        self._rock_grid = grid
        # per action: kind (0 move, 1 sample, 2 check) and argument (index in MOVES / rock)
        self._kind = np.array([0] * len(MOVES) + [1] + [2] * len(cells), dtype=np.int64)
        self._arg = np.array(list(range(len(MOVES))) + [0] + list(range(len(cells))), dtype=np.int64)
        # check accuracy per cell (x = size: the rover has left) and rock, as check_accuracy gives it
        self._accuracy = np.array([[[self.check_accuracy(x, y, r) for r in range(len(cells))]
                                    for y in range(c.size)] for x in range(c.size + 1)])
        self._uniforms = UniformBuffer()  # step_array's check noise, drawn into kept memory

    @property
    def n_rocks(self) -> int:
        return len(self.config.rocks)

    def actions(self) -> tuple[str, ...]:
        return self._actions

    def encode(self, x: int, y: int, mask: int) -> int:
        """The int state of the rover at (x, y) with good-rock bit mask ``mask``."""
        n = self.config.size
        return int((mask * n + y) * (n + 1) + x)

    def decode(self, state: int) -> tuple[int, int, int]:
        """(x, y, good_mask) of an int state."""
        n = self.config.size
        rest, x = divmod(int(state), n + 1)
        mask, y = divmod(rest, n)
        return x, y, mask

    def initial_particles(self, n: int, rng: np.random.Generator) -> list[int]:
        """``n`` states at the start cell with every rock good or bad with probability 1/2."""
        masks = rng.integers(0, 1 << self.n_rocks, size=n)
        x, y = self.config.start
        return [self.encode(x, y, int(m)) for m in masks]

    def check_accuracy(self, x: int, y: int, rock: int) -> float:
        """Probability that checking ``rock`` from cell (x, y) reports its true quality."""
        rx, ry = self.config.rocks[rock]
        d = float(np.hypot(x - rx, y - ry))
        return 0.5 * (1.0 + 2.0 ** (-d / self.config.half_efficiency_distance))

    def step(self, state: int, action: str, rng: np.random.Generator) -> tuple[int, str, float, bool]:
        u = rng.random()
        c = self.config
        x, y, mask = self.decode(state)
        if action in MOVES:
            dx, dy = MOVES[action]
            if x + dx >= c.size:
                return self.encode(c.size, y, mask), "none", c.exit_reward, True
            nx, ny = min(max(x + dx, 0), c.size - 1), min(max(y + dy, 0), c.size - 1)
            return self.encode(nx, ny, mask), "none", 0.0, False
        if action == "sample":
            rock = self._rock_at.get((x, y))
            if rock is None or not (mask >> rock) & 1:
                return state, "none", c.bad_sample_reward, False
            return self.encode(x, y, mask & ~(1 << rock)), "none", c.good_sample_reward, False
        rock = self._check_index(action)
        good = (mask >> rock) & 1
        correct = u < self.check_accuracy(x, y, rock)
        return state, OBSERVATIONS[1 if bool(good) == correct else 2], 0.0, False

    def states_array(self, states) -> np.ndarray:
        """States as the int64 array ``step_array`` works on (the solver's array protocol)."""
        return np.asarray(states, dtype=np.int64).reshape(-1)

    def rock_at(self, x: int, y: int) -> int | None:
        """Index of the rock at cell (x, y), None if there is none."""
        return self._rock_at.get((x, y))

    def action_index(self, action: str) -> int:
        """Position of ``action`` in ``actions()``."""
        if action in MOVES:
            return _MOVE_INDEX[action]
        if action == "sample":
            return len(MOVES)
        return len(MOVES) + 1 + self._check_index(action)

    def observation(self, code: int) -> str:
        """The observation ``step`` reports for ``step_array``'s observation code."""
        return OBSERVATIONS[int(code)]

    def step_array(self, s: np.ndarray, actions: np.ndarray, rng: np.random.Generator
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``step`` of every state in an int64 array, state i taking action ``actions()[actions[i]]``.

        Returns (next states, observation codes, rewards, terminals). Draws one uniform per state
        in array order -- for one action exactly what ``step_batch`` and repeated ``step`` draw --
        and runs one compiled loop (``_step_kernel``).
        """
        s = np.ascontiguousarray(s, dtype=np.int64)
        a = np.ascontiguousarray(actions, dtype=np.int64)
        if a.shape != s.shape or (a.size and (a.min() < 0 or a.max() >= len(self._actions))):
            raise InputError(f"actions must be {s.shape} indices into the {len(self._actions)} actions")
        u = self._uniforms.draw(s.size, rng)
        c = self.config
        nxt = np.empty_like(s)
        obs = np.empty(s.size, np.int64)
        rew = np.empty(s.size, np.float64)
        term = np.empty(s.size, np.bool_)
        _step_kernel(s, a, self._kind, self._arg, u, c.size, self._rock_grid, self._accuracy,
                     float(c.exit_reward), float(c.good_sample_reward), float(c.bad_sample_reward),
                     nxt, obs, rew, term)
        return nxt, obs, rew, term

    def step_batch(self, states: list[int], action: str, rng: np.random.Generator
                   ) -> tuple[list[int], list[str], np.ndarray, np.ndarray]:
        s = self.states_array(states)
        nxt, obs, rew, term = self.step_array(s, np.full(s.size, self.action_index(action)), rng)
        return nxt.tolist(), _OBS_ARRAY[obs].tolist(), rew.astype(np.float64), term

    def _check_index(self, action: str) -> int:
        if action.startswith("check-"):
            try:
                rock = int(action[len("check-"):])
            except ValueError:
                rock = -1
            if 0 <= rock < self.n_rocks:
                return rock
        raise InputError(f"unknown RockSample action {action!r}; expected one of {self._actions}")


@njit(cache=True)
def _step_kernel(s, a, kinds, args, u, n, rock_grid, accuracy, exit_reward, good_reward, bad_reward,
                 nxt, obs, rew, term):
    """The RockSample step of every state ``s[i]`` under action index ``a[i]`` (see ``RockSample.step``)."""
    row = n * (n + 1)  # state increment of one bit of the good-rock mask
    for i in range(s.size):
        st = s[i]
        x = st % (n + 1)
        rest = st // (n + 1)
        y = rest % n
        mask = rest // n
        kind = kinds[a[i]]
        arg = args[a[i]]
        nxt[i] = st
        obs[i] = 0
        rew[i] = 0.0
        term[i] = False
        if kind == 0:
            dx = _MOVE_DXDY[arg, 0]
            dy = _MOVE_DXDY[arg, 1]
            if x + dx >= n:
                nxt[i] = st - x + n
                rew[i] = exit_reward
                term[i] = True
            else:
                nx = min(max(x + dx, 0), n - 1)
                ny = min(max(y + dy, 0), n - 1)
                nxt[i] = st + (nx - x) + (ny - y) * (n + 1)
        elif kind == 1:
            rock = rock_grid[x, y] if x < n else -1
            if rock >= 0 and (mask >> rock) & 1:
                rew[i] = good_reward
                nxt[i] = st - (np.int64(1) << rock) * row
            else:
                rew[i] = bad_reward
        else:
            good = (mask >> arg) & 1
            obs[i] = 1 if (good == 1) == (u[i] < accuracy[x, y, arg]) else 2


class RockSampleExitLeaf(RockSample):
    """RockSample whose plans value what lies beyond their horizon by the simplest policy there is:
    drive east and exit (``leaf_value``). A lower bound of the true value (DESPOT's usual default
    policy on RockSample); without it a finite-horizon plan sees no reward in the exit until the
    exit is within its horizon."""

    def leaf_value(self, states: np.ndarray, discount: float) -> np.ndarray:
        """Discounted return from each state on of moving east until the rover leaves the map."""
        n = self.config.size
        x = np.asarray(states, dtype=np.int64) % (n + 1)
        steps = np.maximum(n - x, 1)  # east moves to leave; the last one pays the exit reward
        return np.where(x >= n, 0.0, float(self.config.exit_reward) * float(discount) ** (steps - 1))


class RockSampleMDPLeaf(RockSample):
    """RockSample whose plans value each state beyond their horizon by its fully observable value
    (the QMDP approximation): the best discounted return were the rocks' qualities known, by value
    iteration over every (cell, good-rock mask) with the model's own moves and samples. An upper
    bound of what a policy that must still check can collect; the estimate DESPOT-style solvers use
    as their upper bound and that makes a finite horizon see the rocks and the exit behind it."""

    def __init__(self, config: RockSampleConfig | None = None) -> None:
        super().__init__(config)
        self._values: dict[float, np.ndarray] = {}
        self._greedy: dict[float, np.ndarray] = {}
        self._steps: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] | None = None

    def _q_values(self, v: np.ndarray, discount: float) -> np.ndarray:
        """(moves + sample, states): reward plus discounted ``v`` of the next state, every state
        (moves and samples draw no noise that matters; checks change nothing when all is known)."""
        all_states = np.arange(v.size, dtype=np.int64)
        if self._steps is None:
            rng = np.random.default_rng(0)
            self._steps = [self.step_array(all_states, np.full(v.size, a, np.int64), rng)
                           for a in range(len(MOVES) + 1)]
        return np.array([r + discount * np.where(t, 0.0, v[ns]) for ns, _, r, t in self._steps])

    def mdp_values(self, discount: float) -> np.ndarray:
        """V[state] for every int state (exited states 0), computed once per discount."""
        key = float(discount)
        if key not in self._values:
            c = self.config
            v = np.zeros((1 << self.n_rocks) * c.size * (c.size + 1))
            exited = np.arange(v.size) % (c.size + 1) == c.size
            for _ in range(v.size):  # deterministic: exact after the longest path
                q = self._q_values(v, key).max(axis=0)
                q[exited] = 0.0
                if np.array_equal(q, v):
                    break
                v = q
            self._values[key] = v
        return self._values[key]

    def leaf_value(self, states: np.ndarray, discount: float) -> np.ndarray:
        """The fully observable value of each state (``mdp_values``)."""
        return self.mdp_values(discount)[np.asarray(states, dtype=np.int64)]

    def greedy_action(self, state: int, discount: float) -> str:
        """The best action were the rocks' qualities known (a move or a sample; a check never
        gains there): the default policy that gives a tree search's rollouts the same knowledge
        as ``leaf_value`` gives PPGI. A table over all states, built once per discount."""
        key = float(discount)
        if key not in self._greedy:  # first best: the moves, then sample
            self._greedy[key] = np.argmax(self._q_values(self.mdp_values(key), key), axis=0)
        return self._actions[int(self._greedy[key][int(state)])]
