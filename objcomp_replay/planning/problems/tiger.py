"""The Tiger problem (Kaelbling, Littman & Cassandra 1998), the smallest POMDP with a real dilemma.

A tiger is behind the left or the right door. Listening costs 1 and tells the tiger's side with
probability 0.85; opening the tiger's door costs 100, the other door pays 10; after a door is
opened the problem resets (the tiger is placed at random and the next observation is noise). Its
finite-horizon optimal values are computable exactly, which is what makes it a solver test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from objcomp_replay.errors import InputError

LEFT, RIGHT = 0, 1  # states: the side the tiger is on
ACTIONS = ("listen", "open-left", "open-right")
OBSERVATIONS = ("hear-left", "hear-right")
_OBS_ARRAY = np.array(OBSERVATIONS, dtype=object)


@dataclass(frozen=True)
class TigerConfig:
    """Rewards and sensor accuracy; defaults are the classic values."""

    listen_reward: float = -1.0
    listen_accuracy: float = 0.85
    wrong_door_reward: float = -100.0
    right_door_reward: float = 10.0


class Tiger:
    """Generative Tiger model; states are ``LEFT``/``RIGHT``, observations the strings in OBSERVATIONS.

    Every step draws exactly two uniforms (sensor noise or reset side, then the reset observation),
    whatever the action, so ``step_batch`` on n states consumes the random stream exactly as n
    ``step`` calls do.
    """

    def __init__(self, config: TigerConfig | None = None) -> None:
        self.config = config or TigerConfig()
        if not 0.0 <= self.config.listen_accuracy <= 1.0:
            raise InputError(f"listen_accuracy must be in [0, 1], got {self.config.listen_accuracy}")

    def actions(self) -> tuple[str, ...]:
        return ACTIONS

    def initial_particles(self, n: int, rng: np.random.Generator) -> list[int]:
        """``n`` states from the uniform initial belief."""
        return (rng.random(n) < 0.5).astype(np.int64).tolist()

    def step(self, state: int, action: str, rng: np.random.Generator) -> tuple[int, str, float, bool]:
        u = rng.random(2)
        c = self.config
        if action == "listen":
            correct = u[0] < c.listen_accuracy
            heard = state if correct else 1 - state
            return state, OBSERVATIONS[heard], c.listen_reward, False
        opened = self._door(action)
        reward = c.wrong_door_reward if opened == state else c.right_door_reward
        return (LEFT if u[0] < 0.5 else RIGHT), OBSERVATIONS[LEFT if u[1] < 0.5 else RIGHT], reward, False

    def step_batch(self, states: list[int], action: str, rng: np.random.Generator
                   ) -> tuple[list[int], list[str], np.ndarray, np.ndarray]:
        s = np.asarray(states, dtype=np.int64)
        u = rng.random((s.size, 2))
        c = self.config
        if action == "listen":
            heard = np.where(u[:, 0] < c.listen_accuracy, s, 1 - s)
            rew = np.full(s.size, c.listen_reward)
            nxt = s
        else:
            opened = self._door(action)
            rew = np.where(s == opened, c.wrong_door_reward, c.right_door_reward).astype(np.float64)
            nxt = np.where(u[:, 0] < 0.5, LEFT, RIGHT)
            heard = np.where(u[:, 1] < 0.5, LEFT, RIGHT)
        return nxt.tolist(), _OBS_ARRAY[heard].tolist(), rew, np.zeros(s.size, dtype=bool)

    @staticmethod
    def _door(action: str) -> int:
        if action == "open-left":
            return LEFT
        if action == "open-right":
            return RIGHT
        raise InputError(f"unknown Tiger action {action!r}; expected one of {ACTIONS}")
