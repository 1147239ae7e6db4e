"""The four methods on hand-built scenes whose sensible choice is known."""

from __future__ import annotations

import numpy as np
import pytest

from objcomp_replay.errors import InputError
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.methods import decide
from objcomp_replay.planning.manipulation.synthetic import BoxPatch, make_belief, make_percept
from objcomp_replay.methods import names
from objcomp_replay.types import Action

METHODS = tuple(names())  # every registered method

FAST = PlannerConfig(horizon=3, width=3, n_particles=200, iterations=6)
# the paper's success model (quality enters linearly, as before docs/success-calibration.md): the
# scenes of the paper's figures, whose greedy choices follow from that model
PAPER = PlannerConfig(horizon=3, width=3, n_particles=200, iterations=6, quality_exponent=1.0)


def smart_pomdp_scene():
    """fig:smart_pomdp: a red lego block either separate from or part of a larger blue object."""
    boxes = [BoxPatch(-0.06, -0.02, 0.0, 0.02, 0.04, p_red=0.05),
             BoxPatch(0.0, -0.015, 0.03, 0.015, 0.03, p_red=0.95)]
    belief = make_belief([[0, 1], [0, 0]], [0.55, 0.45], hidden_prob=[0.0, 0.0, 0.0],
                         hidden_p_red=0.5)
    return make_percept(boxes), belief


def check_decision(d, belief) -> None:
    assert len(d.candidates) == d.values.size
    i = d.candidates.index(d.action)
    assert d.value == pytest.approx(d.values[i])
    assert d.stop == (d.action.kind == "stop") == (d.grasp is None)
    if not d.stop:
        assert d.grasp.hypothesis == belief.hypotheses[d.action.target]
    assert "total" in d.timings


def test_smart_pomdp_moves_the_non_red_part_first() -> None:
    pc, belief = smart_pomdp_scene()
    greedy = decide("max-utility", belief, pc, [], "search", config=PAPER)
    best = decide("best-segmentation", belief, pc, [], "search", config=FAST)
    assert greedy.action == Action("grasp", 1, "red_box") == best.action
    # with the calibrated model (quality ** 0.2) a grasp on the red part may lift the whole
    # red-and-blue object (as the physics does), which does not belong in the red box: Maximum
    # utility then values it below stopping, and the POMDP still moves the blue part first
    calibrated = decide("max-utility", belief, pc, [], "search", config=FAST)
    red_to_red = dict(zip(calibrated.candidates, calibrated.values))[Action("grasp", 1, "red_box")]
    assert red_to_red < 0 < dict(zip(greedy.candidates, greedy.values))[Action("grasp", 1, "red_box")]
    assert calibrated.stop
    red_part = belief.hypotheses.index((1,))
    for seed in (0, 1, 2):
        d = decide("pomdp", belief, pc, [], "search", config=FAST, seed=seed)
        check_decision(d, belief)
        # the blue part (or the blue part with whatever is attached to it) goes to the green box;
        # the grasp of the union never acts on the red block alone (its quality there is 0)
        assert d.action.destination == "green_box" and d.action.target != red_part, d.action.label
        values = dict(zip(d.candidates, d.values))
        assert d.value > values[Action("grasp", red_part, "red_box")]
        assert d.info["action_set_ratio"] == pytest.approx(1.0)
    check_decision(greedy, belief)
    check_decision(best, belief)


def test_clearing_best_segmentation_stops_where_max_utility_finds_an_object() -> None:
    # three patches of which the likeliest composition makes one 12 cm wide (ungraspable) object
    boxes = [BoxPatch(-0.06, -0.06, 0.0, 0.0, 0.03), BoxPatch(0.0, -0.06, 0.06, 0.0, 0.03),
             BoxPatch(-0.06, 0.0, 0.06, 0.05, 0.03)]
    pc = make_percept(boxes)
    belief = make_belief([[0, 0, 0], [0, 0, 1], [0, 1, 2]], [0.5, 0.3, 0.2])
    best = decide("best-segmentation", belief, pc, [], "clearing", config=FAST)
    assert best.stop and best.values.size == 1
    util = decide("max-utility", belief, pc, [], "clearing", config=FAST)
    assert not util.stop and util.value > 0.3
    assert belief.hypotheses[util.action.target] in [(0,), (1,), (2,)]
    pomdp = decide("pomdp", belief, pc, [], "clearing", config=FAST)
    assert not pomdp.stop and pomdp.value > util.value  # several moves ahead collect more
    for d in (best, util, pomdp):
        check_decision(d, belief)


def test_search_best_segmentation_stops_without_red_in_the_likeliest_composition() -> None:
    boxes = [BoxPatch(-0.05, -0.015, 0.0, 0.015, 0.03, p_red=0.1),
             BoxPatch(0.0, -0.015, 0.03, 0.015, 0.03, p_red=0.97)]
    pc = make_percept(boxes)
    belief = make_belief([[0, 0], [0, 1]], [0.6, 0.4])  # likeliest: one red/blue object
    best = decide("best-segmentation", belief, pc, [], "search", config=FAST)
    assert best.stop
    util = decide("max-utility", belief, pc, [], "search", config=PAPER)
    assert util.action == Action("grasp", belief.hypotheses.index((1,)), "red_box")


def test_hallucination_clears_a_big_occluder_to_look_behind_it() -> None:
    boxes = [BoxPatch(-0.03, -0.02, 0.03, 0.02, 0.08, p_red=0.02)]
    pc = make_percept(boxes)
    plain = make_belief([[0]])
    hidden = make_belief([[0]], hidden_prob=[0.9], hidden_p_red=0.8)
    d_plain = decide("pomdp", plain, pc, [], "search", config=FAST)
    d_hall = decide("pomdp-hallucination", hidden, pc, [], "search", config=FAST)
    assert d_plain.stop  # nothing red anywhere: nothing to gain
    assert d_hall.action == Action("grasp", 0, "green_box") and d_hall.value > 0.2
    assert decide("max-utility", hidden, pc, [], "search", config=FAST).stop


def test_decisions_are_pure_functions_of_inputs_and_seed() -> None:
    pc, belief = smart_pomdp_scene()
    for method in METHODS:
        a = decide(method, belief, pc, [], "search", config=FAST, seed=42)
        b = decide(method, belief, pc, [], "search", config=FAST, seed=42)
        assert a.action == b.action and a.candidates == b.candidates
        assert np.array_equal(a.values, b.values, equal_nan=True) and a.info == b.info
        assert a.seed == 42


def test_bad_inputs_raise_input_errors() -> None:
    pc, belief = smart_pomdp_scene()
    with pytest.raises(InputError):
        decide("random", belief, pc, [], "search")
    with pytest.raises(InputError):
        decide("max-utility", belief, pc, [], "sorting")
    nohidden = make_belief([[0, 1]])
    with pytest.raises(InputError):
        decide("pomdp-hallucination", nohidden, pc, [], "search", config=FAST)
    other = make_percept([BoxPatch(0, 0, 0.02, 0.02, 0.02)])
    with pytest.raises(InputError):
        decide("max-utility", belief, other, [], "search")


def test_an_empty_table_stops_every_method() -> None:
    from objcomp_replay.types import Belief, Percept

    pc = Percept(patch_labels=np.full((4, 4), -1, np.int32), patches=[], pair_prob=np.zeros((0, 0)),
                 edges=np.zeros((0, 2), np.int64), T_world_camera=np.eye(4),
                 boundary_pixels=np.zeros((0, 1), np.int64), occluding_pixels=np.zeros((0, 1), np.int64))
    belief = Belief(labels=np.zeros((1, 0), np.int32), weights=np.ones(1), hypotheses=[],
                    composition_hypotheses=[np.zeros(0, np.int64)], hypothesis_prob=np.zeros(0),
                    same_object=np.zeros((0, 0)), hidden_prob=np.zeros(0), hidden_p_red=0.5)
    for method in METHODS:
        for task in ("clearing", "search"):
            d = decide(method, belief, pc, [], task, config=FAST)
            assert d.stop and d.grasp is None and d.candidates == [Action.stop()]
