"""SharedTables: methods deciding on one step share its hypothesis table, and only when the
builder would read the same inputs (a hallucinating belief shares the plain one's table)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from objcomp_replay.belief import estimate_belief, hallucinate
from objcomp_replay.methods import SharedTables, decide
from objcomp_replay.planning.manipulation import HistorySuccessModel, PlannerConfig
from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table, same_table_beliefs
from objcomp_replay.planning.manipulation.synthetic import make_percept, pile
from objcomp_replay.types import Workspace


def _scene():
    boxes, pair = pile(3, 2, seed=3)
    percept = make_percept(boxes, pair_prob=pair)
    belief = estimate_belief(percept, [], success_model=HistorySuccessModel(), workspace=Workspace(),
                             seed=3)
    return percept, belief


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in
               ("occlusion", "occlusion_drop", "p_red", "quality", "feasible", "blockers", "repeat",
                "hyp_prob", "membership", "weights")) and a.hypotheses == b.hypotheses


def test_a_hallucinated_belief_shares_the_plain_beliefs_table():
    percept, plain = _scene()
    hal = hallucinate(plain, percept, Workspace())
    assert hal.hidden_prob is not None and plain.hidden_prob is None
    assert same_table_beliefs(plain, hal)
    config = PlannerConfig()
    shared = SharedTables()
    history: list = []
    first = shared.table(percept, plain, history, config)
    assert shared.table(percept, hal, history, config) is first
    assert _same(first, build_hypothesis_table(percept, hal, history, config))


def test_other_weights_other_inputs_or_settings_build_their_own_table():
    percept, plain = _scene()
    shifted = replace(plain, weights=np.roll(plain.weights, 1))
    assert not same_table_beliefs(plain, shifted)
    config = PlannerConfig()
    shared = SharedTables()
    history: list = []
    first = shared.table(percept, plain, history, config)
    assert shared.table(percept, shifted, history, config) is not first
    assert shared.table(percept, plain, [], config) is not first  # another history object
    assert shared.table(percept, plain, history, replace(config, cell=config.cell * 2)) is not first


def test_decisions_with_shared_tables_equal_decisions_without():
    percept, plain = _scene()
    hal = hallucinate(plain, percept, Workspace())
    shared = SharedTables()
    history: list = []
    for method, belief in (("max-utility", plain), ("pomdp", plain), ("pomdp-hallucination", hal)):
        alone = decide(method, belief, percept, history, "search", seed=5)
        together = decide(method, belief, percept, history, "search", seed=5, shared=shared)
        assert together.action == alone.action and together.value == alone.value
        np.testing.assert_array_equal(together.values, alone.values)
