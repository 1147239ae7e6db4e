"""PPGI on a small RockSample against its exact finite-horizon optimum, plus the model's mechanics.

Instance: RockSample(3, 2), rocks at (1, 1) and (2, 0), start (0, 1), discount 0.95, horizon 5.
No published value exists for a horizon-limited instance, so the reference is computed exactly here:
rocks are independent a priori and a check informs only its own rock, so the belief stays a product
of per-rock probabilities and a dynamic programme over (cell, probabilities) is exact. Margin: the
PPGI policy's exact value must be within 5 % of the optimum (it reaches the optimum on all seeds
tried while writing this test).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from objcomp_replay.errors import InputError
from objcomp_replay.planning.ppgi import PPGI, PolicyGraph
from objcomp_replay.planning.ppgi.settings import PPGISettings
from objcomp_replay.planning.problems import RockSample, RockSampleConfig
from objcomp_replay.planning.problems.rocksample_episode import (
    ROCKSAMPLE_7_8,
    RockSampleSettings,
    RockBelief,
    run_episode,
)

CFG = RockSampleConfig(size=3, rocks=((1, 1), (2, 0)), start=(0, 1))
MODEL = RockSample(CFG)
GAMMA = 0.95
MOVES = {"north": (0, 1), "south": (0, -1), "east": (1, 0), "west": (-1, 0)}


def outcomes(x: int, y: int, p: tuple[float, ...], action: str):
    """(probability, observation, x', y', p', reward, terminal) of ``action`` at belief (x, y, p)."""
    if action in MOVES:
        dx, dy = MOVES[action]
        if x + dx >= CFG.size:
            return [(1.0, "none", x, y, p, CFG.exit_reward, True)]
        nx, ny = min(max(x + dx, 0), CFG.size - 1), min(max(y + dy, 0), CFG.size - 1)
        return [(1.0, "none", nx, ny, p, 0.0, False)]
    if action == "sample":
        if (x, y) not in CFG.rocks:
            return [(1.0, "none", x, y, p, CFG.bad_sample_reward, False)]
        i = CFG.rocks.index((x, y))
        r = p[i] * CFG.good_sample_reward + (1 - p[i]) * CFG.bad_sample_reward
        q = list(p)
        q[i] = 0.0
        return [(1.0, "none", x, y, tuple(q), r, False)]
    i = int(action.split("-")[1])
    rx, ry = CFG.rocks[i]
    eta = 0.5 * (1 + 2 ** (-np.hypot(x - rx, y - ry) / CFG.half_efficiency_distance))
    p_good = p[i] * eta + (1 - p[i]) * (1 - eta)
    out = []
    for obs, po, post in (("good", p_good, p[i] * eta / p_good if p_good > 0 else 0.0),
                          ("bad", 1 - p_good, p[i] * (1 - eta) / (1 - p_good) if p_good < 1 else 0.0)):
        if po > 0:
            q = list(p)
            q[i] = post
            out.append((po, obs, x, y, tuple(q), 0.0, False))
    return out


@cache
def optimal_value(x: int, y: int, p: tuple[float, ...], h: int) -> float:
    if h == 0:
        return 0.0
    return max(sum(po * (r + (0.0 if term else GAMMA * optimal_value(nx, ny, q, h - 1)))
                   for po, _, nx, ny, q, r, term in outcomes(x, y, p, a)) for a in MODEL.actions())


def graph_value(graph: PolicyGraph | None, x: int, y: int, p: tuple[float, ...]) -> float:
    if graph is None:
        return 0.0
    return sum(po * (r + (0.0 if term else GAMMA * graph_value(graph.advance(o, use_default=True), nx, ny, q)))
               for po, o, nx, ny, q, r, term in outcomes(x, y, p, graph.action))


@pytest.mark.parametrize("seed", [0, 1])
def test_ppgi_within_5_percent_of_exact_optimum(seed):
    n, h = 500, 5
    planner = PPGI(MODEL, horizon=h, width=5, n_particles=n, iterations=20, discount=GAMMA, seed=seed,
                   rollout_depth=0)  # the finite-horizon problem: nothing after the horizon
    graph = planner.plan(MODEL.initial_particles(n, np.random.default_rng(seed)))
    p0 = (0.5, 0.5)
    opt = optimal_value(*CFG.start, p0, h)
    achieved = graph_value(graph, *CFG.start, p0)
    assert achieved <= opt + 1e-9
    assert achieved >= 0.95 * opt, (achieved, opt)


def test_encode_decode_round_trip_and_exit():
    for x in range(CFG.size + 1):
        for y in range(CFG.size):
            for mask in range(4):
                assert MODEL.decode(MODEL.encode(x, y, mask)) == (x, y, mask)
    s = MODEL.encode(2, 1, 3)
    nxt, obs, r, term = MODEL.step(s, "east", np.random.default_rng(0))
    assert term and r == CFG.exit_reward and obs == "none"


def test_sampling_a_good_rock_pays_once():
    s = MODEL.encode(1, 1, 0b01)
    rng = np.random.default_rng(0)
    s2, _, r1, _ = MODEL.step(s, "sample", rng)
    _, _, r2, _ = MODEL.step(s2, "sample", rng)
    assert (r1, r2) == (CFG.good_sample_reward, CFG.bad_sample_reward)
    assert MODEL.decode(s2) == (1, 1, 0)


def test_step_batch_equals_repeated_step_bit_for_bit():
    states = MODEL.initial_particles(64, np.random.default_rng(3))
    states = [MODEL.encode(x, y, MODEL.decode(s)[2]) for s, (x, y) in
              zip(states, [(i % 3, (i // 3) % 3) for i in range(64)])]
    for action in MODEL.actions():
        r1, r2 = np.random.default_rng(11), np.random.default_rng(11)
        single = [MODEL.step(s, action, r1) for s in states]
        ns, obs, rew, term = MODEL.step_batch(states, action, r2)
        assert ns == [o[0] for o in single]
        assert obs == [o[1] for o in single]
        assert rew.tolist() == [o[2] for o in single]
        assert term.tolist() == [o[3] for o in single]


def test_check_accuracy_falls_with_distance():
    near, far = MODEL.check_accuracy(1, 1, 0), MODEL.check_accuracy(0, 2, 1)
    assert near == 1.0 and 0.5 < far < near


def test_bad_configuration_and_action_raise():
    with pytest.raises(InputError):
        RockSample(RockSampleConfig(size=3, rocks=((1, 1), (1, 1))))
    with pytest.raises(InputError):
        RockSample(RockSampleConfig(size=3, rocks=((5, 1),)))
    with pytest.raises(InputError):
        MODEL.step(MODEL.encode(0, 0, 0), "check-9", np.random.default_rng(0))


# --------------------------------------------------------------------------- RockSample(7, 8)
RS78 = RockSample(ROCKSAMPLE_7_8)


def test_step_array_with_mixed_actions_equals_step_in_order():
    rng = np.random.default_rng(4)
    states = [RS78.encode(int(x), int(y), int(m)) for x, y, m in
              zip(rng.integers(0, 7, 300), rng.integers(0, 7, 300), rng.integers(0, 256, 300))]
    acts = rng.integers(0, len(RS78.actions()), 300)
    r1, r2 = np.random.default_rng(9), np.random.default_rng(9)
    single = [RS78.step(s, RS78.actions()[a], r1) for s, a in zip(states, acts)]
    ns, obs, rew, term = RS78.step_array(RS78.states_array(states), acts, r2)
    assert ns.tolist() == [o[0] for o in single]
    assert [RS78.observation(c) for c in obs] == [o[1] for o in single]
    assert rew.tolist() == [o[2] for o in single] and term.tolist() == [o[3] for o in single]
    with pytest.raises(InputError):
        RS78.step_array(RS78.states_array(states[:2]), np.array([0, 99]), r2)


def test_exact_belief_follows_bayes_and_sampling():
    b = RockBelief(RS78)
    eta = RS78.check_accuracy(0, 3, 1)
    b.update("check-1", "good")
    assert b.p_good[1] == pytest.approx(0.5 * eta / (0.5 * eta + 0.5 * (1 - eta)))
    b.update("south", "none")
    b.update("south", "none")
    assert (b.x, b.y) == (0, 1)
    b.update("sample", "none")  # rock 1 sits at (0, 1): sampled, bad from now on
    assert b.p_good[1] == 0.0 and np.all(b.p_good[[0, 2, 3, 4, 5, 6, 7]] == 0.5)
    parts = b.particles(200, np.random.default_rng(0))
    assert all(RS78.decode(s)[:2] == (0, 1) and not (RS78.decode(s)[2] >> 1) & 1 for s in parts)


def test_closed_loop_episode_is_deterministic_without_a_budget():
    # correctness only (small settings, no clock): the benchmark runs the real evaluation
    s = RockSampleSettings(PPGISettings(horizon=8, width=3, n_particles=60, iterations=3, discount=0.95))
    a = run_episode(s, seed=3, max_steps=12)
    b = run_episode(s, seed=3, max_steps=12)
    assert a.actions == b.actions and a.discounted_return == b.discounted_return
    assert 1 <= a.steps <= 12 and len(a.plan_s) == a.steps and a.passes == [3] * a.steps
    assert np.isfinite(a.discounted_return) and all(x in RS78.actions() for x in a.actions)


def test_warm_start_carries_the_plan_to_the_next_step():
    n = 150
    belief = RockBelief(RS78)
    belief.x, belief.y = 4, 5  # rocks (5, 5) and (6, 3) and the exit within a few moves
    planner = PPGI(RS78, horizon=12, width=4, n_particles=n, iterations=15, discount=GAMMA, seed=0)
    g = planner.plan(belief.particles(n, np.random.default_rng(0)))
    obs = g.observations[0] if g.observations else "none"
    belief.update(g.action, obs)
    nxt = g.advance(obs, use_default=True)
    parts = belief.particles(n, np.random.default_rng(1))
    kw = {"horizon": 12, "width": 4, "n_particles": n, "iterations": 0, "discount": GAMMA, "seed": 1}
    warm = PPGI(RS78, **kw).plan(parts, warm_start=nxt)
    cold = PPGI(RS78, **kw).plan(parts)
    assert warm.stats.warm_started and warm.layers[0][0].action == nxt.action
    # before any pass of its own, the warm graph is the old plan's continuation: worth far more
    # than a random graph
    assert warm.value > cold.value + 1.0, (warm.value, cold.value)
