"""The PPGI solver's contract: determinism, step/step_batch equivalence, advance, warm start, errors."""

from __future__ import annotations

import ast
import time
from pathlib import Path

import numpy as np
import pytest

import objcomp_replay.planning.ppgi as ppgi_module
from objcomp_replay.errors import InputError
from objcomp_replay.planning.ppgi import PPGI, PolicyGraph
from objcomp_replay.planning.problems import RockSample, RockSampleConfig, Tiger


class StepOnly:
    """A model exposing only ``step``: the solver must fall back to one call per particle."""

    def __init__(self, inner) -> None:
        self._inner = inner
        # a wrapper passes the model's declaration on (else its plans would gain rollouts)
        self.horizon_covers_task = getattr(inner, "horizon_covers_task", False)

    def actions(self):
        return self._inner.actions()

    def step(self, state, action, rng):
        return self._inner.step(state, action, rng)


def graph_signature(graph: PolicyGraph):
    return [[(n.action, tuple(sorted(n.edges.items())), n.default, n.value) for n in layer]
            for layer in graph.layers]


def tiger_plan(seed: int = 0, model=None, **kw) -> PolicyGraph:
    model = model or Tiger()
    kw = {"horizon": 3, "width": 4, "n_particles": 300, "iterations": 8, "seed": seed} | kw
    return PPGI(model, **kw).plan(Tiger().initial_particles(kw["n_particles"], np.random.default_rng(5)))


def test_same_seed_same_graph_bit_for_bit():
    a, b = tiger_plan(3), tiger_plan(3)
    assert graph_signature(a) == graph_signature(b)
    assert a.value == b.value and a.action_values == b.action_values
    assert a.stats.value_history == b.stats.value_history


def test_step_only_model_gives_identical_plan():
    # Tiger.step_batch draws the same numbers as repeated Tiger.step, so the solver must produce
    # exactly the same graph whichever path it takes.
    batched = tiger_plan(2)
    looped = tiger_plan(2, model=StepOnly(Tiger()))
    assert graph_signature(batched) == graph_signature(looped)
    assert batched.value == looped.value


class BatchOnly(StepOnly):
    """A model exposing step and step_batch but not the array protocol."""

    def step_batch(self, states, action, rng):
        return self._inner.step_batch(states, action, rng)


def test_step_only_rocksample_identical_plan():
    # step_batch and per-particle step draw the same numbers: identical plans. (The array path
    # steps a whole layer with mixed actions in one call, drawing in particle order: a different,
    # equally distributed stream, so its plans are compared on values in the optimum tests.)
    rs = RockSample(RockSampleConfig(size=3, rocks=((1, 1), (2, 0)), start=(0, 1)))
    parts = rs.initial_particles(100, np.random.default_rng(0))
    kw = {"horizon": 3, "width": 3, "n_particles": 100, "iterations": 3, "discount": 0.95, "seed": 4}
    g1 = PPGI(BatchOnly(rs), **kw).plan(parts)
    g2 = PPGI(StepOnly(rs), **kw).plan(parts)
    assert graph_signature(g1) == graph_signature(g2)
    g3 = PPGI(rs, **kw).plan(parts)  # the array path: same shape, deterministic
    assert graph_signature(g3) == graph_signature(PPGI(rs, **kw).plan(parts))


def test_layers_have_the_promised_shape():
    g = tiger_plan(0, horizon=4, width=3)
    assert [len(layer) for layer in g.layers] == [1, 3, 3, 3]
    for t, layer in enumerate(g.layers[:-1]):
        for node in layer:
            assert all(0 <= j < len(g.layers[t + 1]) for j in node.edges.values())
            assert 0 <= node.default < len(g.layers[t + 1])
    assert g.steps_left == 4 and g.position == (0, 0)
    assert g.stats.iterations == 8 and g.stats.particle_steps > 0


def test_advance_follows_edges_and_reports_unseen():
    g = tiger_plan(1)
    assert set(g.observations) == {"hear-left", "hear-right"}
    nxt = g.advance("hear-left")
    assert nxt is not None and nxt.position == (1, g.node.edges["hear-left"])
    assert g.advance("a roar") is None                     # never sampled: caller should re-plan
    d = g.advance("a roar", use_default=True)
    assert d is not None and d.position == (1, g.node.default)
    last = nxt.advance(nxt.observations[0]) if nxt.observations else nxt.advance("x", True)
    assert last is not None and last.steps_left == 1
    assert last.advance("hear-left", use_default=True) is None   # the graph ends here
    assert np.isfinite(nxt.value) and set(nxt.action_values) <= set(Tiger().actions())


def test_warm_start_reuses_the_advanced_graph():
    model = Tiger()  # the 4-step problem (no estimate past the horizon): values comparable exactly
    n = 500
    parts = model.initial_particles(n, np.random.default_rng(0))
    planner = PPGI(model, horizon=4, width=4, n_particles=n, iterations=12, seed=0, rollout_depth=0)
    g = planner.plan(parts)
    assert g.action == "listen"
    # The real observation was "hear-left": re-weight the belief (P(left) = 0.85) and re-plan.
    rng = np.random.default_rng(1)
    posterior = (rng.random(n) >= 0.85).astype(int).tolist()
    advanced = g.advance("hear-left")
    cold = PPGI(model, horizon=4, width=4, n_particles=n, iterations=0, seed=1, rollout_depth=0).plan(posterior)
    warm = PPGI(model, horizon=4, width=4, n_particles=n, iterations=0, seed=1, rollout_depth=0).plan(
        posterior, warm_start=advanced)
    assert warm.stats.warm_started and not cold.stats.warm_started
    assert [len(layer) for layer in warm.layers] == [1, 4, 4, 4]
    # The first three layers come from the old graph (its remaining policy), so before any
    # improvement the warm graph is already better than a random one (whose root alone takes its
    # best action against the random layers below).
    assert warm.layers[0][0].action == advanced.action
    assert warm.value > cold.value + 2
    improved = PPGI(model, horizon=4, width=4, n_particles=n, iterations=6, seed=1, rollout_depth=0).plan(
        posterior, warm_start=advanced)
    assert improved.value >= warm.value - 3.0 and improved.action_values


def test_warm_start_with_changed_action_set():
    class ListenOrOpenLeft(Tiger):
        def actions(self):
            return ("listen", "open-left")

    g = tiger_plan(0)
    model = ListenOrOpenLeft()
    warm = PPGI(model, horizon=3, width=4, n_particles=200, iterations=2, seed=0).plan(
        model.initial_particles(200, np.random.default_rng(0)), warm_start=g.advance("hear-left"))
    assert all(n.action in ("listen", "open-left") for layer in warm.layers for n in layer)


def test_resampling_and_weighted_particles():
    model = Tiger()
    # 2 weighted states are resampled to n_particles; the result depends only on the belief.
    g = PPGI(model, horizon=2, width=2, n_particles=400, iterations=4, seed=0,
             rollout_depth=0).plan(([0, 1], [0.5, 0.5]))  # the 2-step problem
    assert g.action == "listen" and g.value == pytest.approx(-2.0)


def test_time_budget_below_one_pass_keeps_the_initial_graph():
    # room for the initial evaluation and the root's valuation, none for a pass
    g = tiger_plan(0, iterations=50, time_budget_s=1e-6, pass_share=1.0)
    assert g.stats.iterations == 0 and g.stats.stopped_by_budget
    # a budget shorter than one model call: not even the evaluation ran; the initial graph returns
    assert not g.stats.setup_complete and g.stats.elapsed_s < 0.05
    roomy = tiger_plan(0, iterations=0, time_budget_s=30.0)
    assert roomy.stats.setup_complete and set(roomy.action_values) == set(Tiger().actions())


class SlowTiger(Tiger):
    """Tiger whose every batch step sleeps 2 ms: one improvement pass takes longer than the budget."""

    def step_batch(self, states, action, rng):
        time.sleep(0.002)
        return super().step_batch(states, action, rng)


def test_budget_is_honoured_on_a_slow_model_and_replays_exactly():
    # An improvement pass costs ~ horizon**2 model calls, the evaluation ~ horizon: at horizon 12
    # the first pass starts within the budget and cannot finish in it.
    model = SlowTiger()
    parts = model.initial_particles(200, np.random.default_rng(0))
    kw = {"horizon": 12, "width": 4, "n_particles": 200, "iterations": 1000, "seed": 3, "rollout_depth": 0}
    budget = 0.5
    planner = PPGI(model, time_budget_s=budget, **kw)
    t = time.perf_counter()
    g = planner.plan(parts)
    elapsed = time.perf_counter() - t
    # the promise is +10 %; + 0.05 s for one model call's granularity on a loaded machine
    assert elapsed <= 1.1 * budget + 0.05, elapsed
    assert g.stats.stopped_by_budget and g.stats.iterations < 1000
    assert g.stats.particle_steps > g.stats.cut_pass_steps > 0  # the pass it cut was discarded
    # the recorded pass count re-runs without a clock to the identical graph
    again = planner.fixed(g.stats.iterations, g.stats.pass_share, g.stats.eval_repeats).plan(parts)
    assert graph_signature(again) == graph_signature(g)
    assert again.action_values == g.action_values
    # the value is the fresh final estimate when the budget left room for it (almost always);
    # else the kept one, and the replay's (which has no clock) is then the fresh one
    assert again.stats.final_evaluated
    if g.stats.final_evaluated:
        assert again.value == g.value
    assert not again.stats.stopped_by_budget and again.stats.iterations == g.stats.iterations


def test_budget_within_ten_percent_on_rocksample():
    rs = RockSample(RockSampleConfig(size=7, rocks=((2, 0), (0, 1), (3, 1), (6, 3), (2, 4), (3, 4),
                                                     (5, 5), (1, 6)), start=(0, 3)))
    parts = rs.initial_particles(500, np.random.default_rng(0))
    PPGI(rs, horizon=2, width=2, n_particles=10, iterations=0).plan(parts)  # compile the kernel first
    for budget in (0.5, 1.0):
        planner = PPGI(rs, horizon=20, width=6, n_particles=500, iterations=10_000, discount=0.95,
                       seed=1, time_budget_s=budget)
        t = time.perf_counter()
        g = planner.plan(parts)
        assert time.perf_counter() - t <= 1.1 * budget + 0.05  # (+ one model call, see above)
        assert g.stats.stopped_by_budget and g.stats.particle_steps > 0


def test_discount_weighs_later_layers():
    # Listening twice then nothing: value -1 - gamma.
    model = Tiger()
    g = PPGI(model, horizon=2, width=2, n_particles=200, iterations=5, discount=0.5, seed=0,
             rollout_depth=0).plan(model.initial_particles(200, np.random.default_rng(0)))
    assert g.value == pytest.approx(-1.5)


@pytest.mark.parametrize("kw", [{"horizon": 0}, {"width": 0}, {"n_particles": 0}, {"iterations": -1},
                                {"discount": 0.0}, {"discount": 1.5}, {"time_budget_s": 0.0},
                                {"horizon": 2.5}])
def test_bad_parameters_raise(kw):
    with pytest.raises(InputError):
        PPGI(Tiger(), **kw)


def test_bad_models_and_particles_raise():
    with pytest.raises(InputError):
        PPGI(object())
    planner = PPGI(Tiger(), horizon=2, width=2, n_particles=10, iterations=1)
    with pytest.raises(InputError):
        planner.plan([])
    with pytest.raises(InputError):
        planner.plan(([0, 1], [1.0, -1.0]))
    with pytest.raises(InputError):
        planner.plan([0, 1], warm_start="graph")

    class Unhashable(StepOnly):
        def step(self, state, action, rng):
            s, _, r, t = super().step(state, action, rng)
            return s, [1, 2], r, t

    with pytest.raises(InputError, match="hashable"):
        PPGI(Unhashable(Tiger()), horizon=2, width=2, n_particles=10, iterations=1).plan([0, 1])

    class ShortBatch(Tiger):
        def step_batch(self, states, action, rng):
            ns, obs, rew, term = super().step_batch(states, action, rng)
            return ns[:-1], obs, rew, term

    with pytest.raises(InputError, match="step_batch"):
        PPGI(ShortBatch(), horizon=2, width=2, n_particles=10, iterations=1).plan([0, 1])


def test_terminal_particles_stop_collecting_reward():
    # From next to the exit, driving east ends the episode with +10 and nothing after it.
    rs = RockSample(RockSampleConfig(size=2, rocks=((0, 0),), start=(1, 1)))
    parts = [rs.encode(1, 1, 0)] * 50  # the only rock is bad: nothing to gain but the exit
    g = PPGI(rs, horizon=4, width=3, n_particles=50, iterations=10, discount=1.0, seed=0,
             rollout_depth=0).plan(parts)
    assert g.value == pytest.approx(10.0)
    assert g.action_values["east"] == pytest.approx(10.0)


def test_leaf_value_counts_beyond_the_horizon_exactly_once():
    """A model's ``leaf_value`` is what its states are worth after the last layer, discounted once
    more; terminal states get none. Exit-leaf RockSample two cells from the exit with a horizon of
    one: east (then two moves from the exit, leaf 10 gamma) beats west (four moves, 10 gamma^3)."""
    from objcomp_replay.planning.problems.rocksample import RockSampleExitLeaf

    cfg = RockSampleConfig(size=4, rocks=((0, 0),), start=(1, 1))
    rs, gamma = RockSampleExitLeaf(cfg), 0.9
    parts = [rs.encode(1, 1, 0)] * 20
    g = PPGI(rs, horizon=1, width=1, n_particles=20, iterations=2, discount=gamma, seed=0).plan(parts)
    g_leaf_values = g.action_values
    assert g.action == "east"
    assert g.action_values["east"] == pytest.approx(gamma * 10 * gamma)
    assert g.action_values["west"] == pytest.approx(gamma * 10 * gamma ** 3)
    r_sample = rs.step(parts[0], "sample", np.random.default_rng(0))[2]  # no rock here: a penalty
    assert g.action_values["sample"] == pytest.approx(r_sample + gamma * 10 * gamma ** 2)
    assert g.value == pytest.approx(10 * gamma ** 2)
    # from next to the exit the east move ends the episode: +10 and no leaf after it
    g = PPGI(rs, horizon=2, width=2, n_particles=20, iterations=4, discount=gamma, seed=0).plan(
        [rs.encode(3, 1, 0)] * 20)
    assert g.action_values["east"] == pytest.approx(10.0)
    # without leaf values and with the generic estimate off nothing beyond the horizon counts
    g = PPGI(RockSample(cfg), horizon=1, width=1, n_particles=20, iterations=2, discount=gamma,
             seed=0, rollout_depth=0).plan(parts)
    assert g.action_values["east"] == 0.0
    # a model's own leaf wins over the generic rollouts: the exit leaf's values are exact above
    assert PPGI(rs, horizon=1, width=1, n_particles=20, iterations=2, discount=gamma, seed=0,
                rollout_depth=7).plan(parts).action_values == g_leaf_values

    class BadLeaf(RockSample):
        def leaf_value(self, states, discount):
            return np.full(len(states), np.nan)

    with pytest.raises(InputError, match="leaf_value"):
        PPGI(BadLeaf(cfg), horizon=1, width=1, n_particles=5, iterations=1).plan(parts[:5])


def test_mdp_leaf_is_the_fully_observable_value():
    """RockSampleMDPLeaf's values by hand on RockSample(7, 8): no good rock left -> drive east;
    standing on the only good rock -> sample it, then drive east; and a plan with horizon 1 on
    that rock samples (the leaf sees the exit behind the sample)."""
    from objcomp_replay.planning.problems.rocksample import RockSampleMDPLeaf
    from objcomp_replay.planning.problems.rocksample_episode import ROCKSAMPLE_7_8

    rs, g = RockSampleMDPLeaf(ROCKSAMPLE_7_8), 0.95
    v = rs.mdp_values(g)
    assert v[rs.encode(0, 3, 0)] == pytest.approx(10 * g ** 6)  # seven moves east, the last pays
    assert v[rs.encode(6, 3, 0)] == pytest.approx(10.0)
    on_rock0 = rs.encode(2, 0, 1)  # rock 0 sits at (2, 0)
    assert v[on_rock0] == pytest.approx(10 + g * 10 * g ** 4)
    assert np.all(v[rs.states_array([rs.encode(0, 3, m) for m in range(256)])] >= 10 * g ** 6 - 1e-9)
    plan = PPGI(rs, horizon=1, width=1, n_particles=10, iterations=2, discount=g, seed=0).plan([on_rock0] * 10)
    assert plan.action == "sample"
    assert plan.action_values["sample"] == pytest.approx(10 + g * v[rs.encode(2, 0, 0)])
    # the same knowledge as a rollout policy (for tree searches): sample here, then head east
    assert rs.greedy_action(on_rock0, g) == "sample"
    assert rs.greedy_action(rs.encode(2, 0, 0), g) == "east"
    assert rs.greedy_action(rs.encode(2, 1, 1), g) == "south"  # one cell north of the good rock


def test_solver_imports_nothing_from_manipulation():
    names: set[str] = set()
    for path in Path(ppgi_module.__file__).parent.glob("*.py"):
        tree = ast.parse(path.read_text())
        names |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    project = {m for m in names if m.startswith("objcomp_replay")}
    assert project <= {"objcomp_replay.errors", "objcomp_replay.planning.ppgi.code_table",
                       "objcomp_replay.planning.ppgi.graph", "objcomp_replay.planning.ppgi.settings",
                       "objcomp_replay.planning.ppgi.simulator",
                       "objcomp_replay.planning.ppgi.solver", "objcomp_replay.planning.ppgi.uniforms"}, project


def test_same_plan_in_fresh_processes_with_different_hash_seeds():
    # Replays re-run decisions in other processes: nothing may depend on str hashing or ids.
    import os
    import subprocess
    import sys

    code = ("import numpy as np\n"
            "from objcomp_replay.planning.ppgi import PPGI\n"
            "from objcomp_replay.planning.problems import Tiger\n"
            "m = Tiger()\n"
            "g = PPGI(m, horizon=3, width=3, n_particles=100, iterations=3, seed=9).plan("
            "m.initial_particles(100, np.random.default_rng(0)))\n"
            "print(repr([[(n.action, sorted(n.edges.items()), n.default) for n in l] for l in g.layers]), "
            "repr(g.value))\n")
    outs = []
    for hash_seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed)
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                             check=True)
        outs.append(res.stdout)
    assert outs[0] == outs[1] and outs[0].strip()


class _ListView(StepOnly):
    """A model seen through ``step_batch`` only (the grouped list path)."""

    def step_batch(self, states, action, rng):
        return self._inner.step_batch(states, action, rng)


@pytest.mark.parametrize("large_codes", [False, True])
def test_array_and_grouped_paths_number_new_observations_alike(large_codes):
    """A mixed-action array step meets new observations in array order, the grouped paths in
    action order; the simulator numbers them in action order on both, so the solver's sampling
    over observations (which follows the numbering) cannot tell the paths apart."""
    from objcomp_replay.planning.ppgi.simulator import Simulator

    rs = RockSample(RockSampleConfig())
    big = 1 << 40 if large_codes else 0  # codes like a mixed radix, or RockSample's own 0-2

    class Shifted:  # RockSample whose observation codes are large ints (like a mixed radix)
        def actions(self):
            return rs.actions()

        def step(self, s, a, rng):
            return rs.step(s, a, rng)

        def step_batch(self, states, a, rng):
            return rs.step_batch(states, a, rng)

        def states_array(self, states):
            return rs.states_array(states)

        def step_array(self, S, acts, rng):
            ns, obs, rew, term = rs.step_array(S, acts, rng)
            return ns, obs + big, rew, term

        def observation(self, code):
            return rs.observation(int(code) - big)

    model = Shifted()
    states = rs.initial_particles(6, np.random.default_rng(0))
    check_bad, check_good, move = len(rs.actions()) - 1, len(rs.actions()) - 2, 0
    # array order: checks ("good"/"bad") first; action order: the move ("none", index 0) first
    acts = np.array([check_bad, check_good, move, check_bad, check_good, move])
    a_sim, l_sim = Simulator(model, model.actions()), Simulator(_ListView(model), model.actions())
    _, ca, _, _ = a_sim.step(a_sim.states(states), acts, np.random.default_rng(1))
    _, cl, _, _ = l_sim.step(l_sim.states(states), acts, np.random.default_rng(1))
    assert a_sim.keys == l_sim.keys and np.array_equal(ca, cl)
    assert a_sim.keys[0] == "none"  # numbered in action order, not array order


def test_code_table_grows_and_answers_every_key():
    """The compiled observation-code table (large, negative and colliding keys, several growths):
    every inserted key gives its value, every other key -1, and the miss count says how many."""
    from objcomp_replay.planning.ppgi.code_table import CodeTable

    rng = np.random.default_rng(3)
    keys = np.unique(np.concatenate([rng.integers(-(1 << 62), 1 << 62, 5000),
                                     np.arange(0, 1 << 20, 1 << 10),  # same low bits
                                     [-1, 0, 1 << 62]]))
    rng.shuffle(keys)
    table = CodeTable(bits=4)
    truth = {}
    for part in np.array_split(keys, 7):  # grows from 16 slots to > 2 x len(keys)
        vals = rng.integers(0, 1 << 40, part.size)
        table.insert(part.tolist(), vals.tolist())
        truth.update(zip(part.tolist(), vals.tolist()))
    assert len(table) == keys.size == len(truth)
    unknown = np.setdiff1d(rng.integers(-(1 << 62), 1 << 62, 2000), keys)
    query = np.concatenate([keys, unknown, keys[:10]])
    out, misses = table.lookup(query)
    assert misses == unknown.size
    expected = [truth.get(k, -1) for k in query.tolist()]
    assert out.tolist() == expected


def test_uniform_buffer_draws_what_the_generator_draws_and_leaves_it_alike():
    from objcomp_replay.planning.ppgi.uniforms import UniformBuffer

    buf, a, b = UniformBuffer(), np.random.default_rng(5), np.random.default_rng(5)
    for n in (3, 0, 50, 7, 200):  # growing, shrinking, empty
        assert np.array_equal(buf.draw(n, a), b.random(n))
    assert a.bit_generator.state == b.bit_generator.state
    first = buf.draw(4, a)
    buf.draw(4, a)  # the view is reused: callers read it before the next draw
    assert np.shares_memory(first, buf.draw(4, a))
    import pickle

    assert pickle.loads(pickle.dumps(buf)).draw(3, np.random.default_rng(1)).tolist() == \
        np.random.default_rng(1).random(3).tolist()  # pickles carry no buffer, draw the same
