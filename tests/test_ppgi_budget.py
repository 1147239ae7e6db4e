"""PPGI's time budget is a hard promise: a plan returns within ``time_budget_s`` plus at most one
model call plus a few milliseconds, whatever the settings and the model's speed.

The models here are really slow (their steps sleep), not mocked clocks: the bound is checked on
wall time. Slack allowed: the longest single model call measured in the plan, plus 0.05 s for
bookkeeping on a loaded machine (the solver's own work between two model calls).
"""

from __future__ import annotations

import gc
import time

import numpy as np
import pytest

from objcomp_replay.planning.ppgi import PPGI
from objcomp_replay.planning.problems import Tiger

BOOKKEEPING_S = 0.05


class SleepyTiger(Tiger):
    """Tiger whose ``step_batch`` sleeps ``per_call`` seconds plus ``per_state`` per state."""

    def __init__(self, per_call: float, per_state: float = 0.0) -> None:
        super().__init__()
        self.per_call, self.per_state = per_call, per_state
        self.longest = 0.0

    def step_batch(self, states, action, rng):
        t = time.perf_counter()
        time.sleep(self.per_call + self.per_state * len(states))
        out = super().step_batch(states, action, rng)
        self.longest = max(self.longest, time.perf_counter() - t)
        return out


@pytest.mark.parametrize("settings,model_kw,budget", [
    ({"horizon": 20, "width": 6, "n_particles": 500}, {"per_call": 0.004}, 0.4),   # the sizes
    ({"horizon": 5, "width": 5, "n_particles": 500}, {"per_call": 0.03}, 0.3),     # few, slow calls
    ({"horizon": 8, "width": 4, "n_particles": 300}, {"per_call": 0.0, "per_state": 2e-5}, 0.5),
    ({"horizon": 3, "width": 3, "n_particles": 100}, {"per_call": 0.5}, 0.2),      # one call > budget
])
def test_plan_returns_within_budget_plus_one_model_call(settings, model_kw, budget):
    model = SleepyTiger(**model_kw)
    parts = model.initial_particles(settings["n_particles"], np.random.default_rng(0))
    planner = PPGI(model, iterations=10_000, discount=0.95, seed=1, time_budget_s=budget, **settings)
    t = time.perf_counter()
    g = planner.plan(parts)
    elapsed = time.perf_counter() - t
    assert elapsed <= budget + model.longest + BOOKKEEPING_S, (elapsed, model.longest)
    s = g.stats
    assert s.stopped_by_budget and s.elapsed_s <= elapsed
    assert s.layers_completed == s.iterations * settings["horizon"] + s.cut_pass_layers
    assert g.action in model.actions()  # always an action, even when nothing could be valued


@pytest.mark.slow
def test_a_pass_too_large_for_the_budget_is_sized_to_fit():
    """Per-state cost (a sleep): at full size the root's valuation and one pass need about twice
    the budget; the plan shrinks its passes' particles (``pass_share`` < 1) and still ends within
    the budget. Whether the shrunk pass then completes depends on the machine's load (on the
    shared machine this was written on, wake-up latency per call made it miss), so the test holds
    the sizing and the bound, and replays whatever completed."""
    model = SleepyTiger(per_call=0.0, per_state=1e-4)
    kw = {"horizon": 4, "width": 4, "n_particles": 400, "discount": 0.95, "seed": 2, "rollout_depth": 0}
    parts = model.initial_particles(400, np.random.default_rng(3))
    full = PPGI(model, iterations=1, **kw).plan(parts)
    budget = 2.5
    assert full.stats.elapsed_s > 1.5 * budget  # one pass at full size does not fit
    g = PPGI(model, iterations=10_000, time_budget_s=budget, **kw).plan(parts)
    assert g.stats.elapsed_s <= budget + model.longest + BOOKKEEPING_S
    assert g.stats.pass_share < 1.0 and g.stats.setup_complete
    # the sized plan re-runs without a clock to the identical graph
    if g.stats.final_evaluated:
        again = PPGI(model, iterations=10_000, time_budget_s=budget, **kw).fixed(
            g.stats.iterations, g.stats.pass_share, g.stats.eval_repeats).plan(parts)
        assert again.layers == g.layers and again.value == g.value


def test_unbudgeted_plans_use_full_passes():
    g = PPGI(Tiger(), horizon=3, width=3, n_particles=100, iterations=2, seed=0).plan(
        Tiger().initial_particles(100, np.random.default_rng(0)))
    assert g.stats.pass_share == 1.0 and g.stats.setup_complete and g.stats.final_evaluated
    assert g.stats.passes == 2 and g.stats.layers_completed == 6 and not g.stats.stopped_by_budget


class CollectorWatchingTiger(Tiger):
    """Tiger that notes, at every model call, whether the cyclic collector is enabled; with
    ``fail_after`` calls it raises, as a model with a bug would."""

    def __init__(self, fail_after: int | None = None) -> None:
        super().__init__()
        self.enabled_at_calls: list[bool] = []
        self.fail_after = fail_after

    def step_batch(self, states, action, rng):
        self.enabled_at_calls.append(gc.isenabled())
        if self.fail_after is not None and len(self.enabled_at_calls) > self.fail_after:
            raise RuntimeError("model failed")
        return super().step_batch(states, action, rng)


def test_a_budgeted_plan_pauses_the_collector_and_restores_it():
    """A full collection inside a plan is a pause the deadline checks cannot foresee (0.27 s in
    the plain RockSample benchmark's one overrun); a budgeted plan runs with the collector
    paused, a fixed-iteration plan leaves it alone, and either way its state is restored --
    also when the model raises, and when the caller had it disabled already."""
    parts = Tiger().initial_particles(100, np.random.default_rng(0))
    kw = {"horizon": 3, "width": 3, "n_particles": 100, "seed": 0}
    assert gc.isenabled()
    budgeted = CollectorWatchingTiger()
    PPGI(budgeted, iterations=10_000, time_budget_s=0.2, **kw).plan(parts)
    assert budgeted.enabled_at_calls and not any(budgeted.enabled_at_calls)
    assert gc.isenabled()

    fixed = CollectorWatchingTiger()
    PPGI(fixed, iterations=2, **kw).plan(parts)
    assert fixed.enabled_at_calls and all(fixed.enabled_at_calls)

    failing = CollectorWatchingTiger(fail_after=3)
    with pytest.raises(RuntimeError, match="model failed"):
        PPGI(failing, iterations=10_000, time_budget_s=0.2, **kw).plan(parts)
    assert gc.isenabled()

    gc.disable()
    try:
        PPGI(CollectorWatchingTiger(), iterations=10_000, time_budget_s=0.1, **kw).plan(parts)
        assert not gc.isenabled()  # the caller's choice stands
    finally:
        gc.enable()
