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

from objcomp_replay.errors import InputError

MOVES = {"north": (0, 1), "south": (0, -1), "east": (1, 0), "west": (-1, 0)}
OBSERVATIONS = ("none", "good", "bad")
_OBS_ARRAY = np.array(OBSERVATIONS, dtype=object)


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
        if action in MOVES:
            dx, dy = MOVES[action]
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

    def _check_index(self, action: str) -> int:
        if action.startswith("check-"):
            try:
                rock = int(action[len("check-"):])
            except ValueError:
                rock = -1
            if 0 <= rock < self.n_rocks:
                return rock
        raise InputError(f"unknown RockSample action {action!r}; expected one of {self._actions}")
