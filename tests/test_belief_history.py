"""Conditioning on the grasp history: the cases of the paper's figure fig:condition_on_grasp_success."""

from __future__ import annotations

import numpy as np
import pytest

from objcomp_replay.belief import condition_on_history, estimate_belief, hypothesis_occlusion
from objcomp_replay.belief import MCMCParams, unique_grasps
from objcomp_replay.belief.composition import make_belief
from objcomp_replay.belief.history import hypothesis_points
from objcomp_replay.belief.synthetic import box_patch, percept_from
from objcomp_replay.errors import InputError
from objcomp_replay.types import Grasp, GraspRecord, Percept

XS = (-0.045, -0.015, 0.015, 0.045)
# four compositions of four patches in a row; "object 2" of the figure is the hypothesis (2, 3)
COMPS = np.array([[0, 0, 1, 1],    # {0,1} {2,3}     contains (2, 3)
                  [0, 1, 1, 2],    # {0} {1,2} {3}
                  [0, 1, 2, 2],    # {0} {1} {2,3}   contains (2, 3)
                  [0, 0, 0, 0]])   # {0,1,2,3}


def _percept(xs=XS) -> Percept:
    rng = np.random.default_rng(0)
    patches = [box_patch(i, np.array([x, 0.0, 0.05]), 0.03, rng) for i, x in enumerate(xs)]
    n = len(xs)
    e = np.array([(i, i + 1) for i in range(n - 1)], np.int64).reshape(-1, 2)
    return percept_from(patches, np.full((n, n), 0.5), e)


def _prior(comps=COMPS) -> object:
    return make_belief(comps, np.full(len(comps), 1 / len(comps)), stats={}, seed=0)


def _record(percept: Percept, target: tuple[int, ...], success: bool, moved: bool = False,
            step: int = 0) -> GraspRecord:
    pts = hypothesis_points(percept, target)
    c = pts.mean(axis=0)
    g = Grasp(position=c, yaw=0.0, opening=0.04, contacts=np.stack([c, c]), hypothesis=target)
    return GraspRecord(step=step, grasp=g, success=success, target_points=pts, occlusion=0.0,
                       moved_points=pts.copy() if moved else None)


def distance_model(record: GraspRecord, points: np.ndarray, occlusion: float) -> float:
    """Easy when the grasp lands near the hypothesis centre, impossible off its extent."""
    c = points.mean(axis=0)
    reach = np.max(np.linalg.norm(points[:, :2] - c[:2], axis=1))
    d = np.linalg.norm(np.asarray(record.grasp.position)[:2] - c[:2])
    return 0.9 * max(0.0, 1.0 - d / reach) * (1.0 - occlusion)


def _weight_of(belief, row) -> float:
    hit = np.flatnonzero((belief.labels == np.asarray(row)).all(axis=1))
    return float(belief.weights[hit[0]])


def test_success_eliminates_compositions_without_the_moved_object() -> None:
    pc = _percept()
    b = condition_on_history(_prior(), pc, [_record(pc, (2, 3), True, moved=True)], distance_model)
    assert not b.degenerate
    assert _weight_of(b, COMPS[0]) == pytest.approx(0.5)
    assert _weight_of(b, COMPS[2]) == pytest.approx(0.5)
    assert _weight_of(b, COMPS[1]) == 0.0 and _weight_of(b, COMPS[3]) == 0.0
    assert b.hypothesis_prob[b.hypotheses.index((2, 3))] == pytest.approx(1.0)
    assert b.stats["history"]["n_excluded"] == 2


def test_failure_lowers_compositions_that_contain_the_grasped_object() -> None:
    pc = _percept()
    prior = _prior()
    b = condition_on_history(prior, pc, [_record(pc, (2, 3), False)], distance_model)
    h23 = b.hypotheses.index((2, 3))
    assert b.hypothesis_prob[h23] < prior.hypothesis_prob[h23] - 0.1
    assert _weight_of(b, COMPS[0]) < _weight_of(b, COMPS[1])
    assert _weight_of(b, COMPS[2]) < _weight_of(b, COMPS[1])
    assert b.weights.sum() == pytest.approx(1.0)


def test_success_has_no_effect_once_the_moved_object_is_gone() -> None:
    before = _percept()
    rec = _record(before, (2, 3), True, moved=True)
    later = _percept(XS[:2])  # patches 2 and 3 left the scene
    comps = np.array([[0, 0], [0, 1]])
    prior = make_belief(comps, np.array([0.3, 0.7]), stats={}, seed=0)
    b = condition_on_history(prior, later, [rec], distance_model)
    assert np.allclose(b.weights, prior.weights) and not b.degenerate


def test_only_unique_grasps_count() -> None:
    pc = _percept()
    once = condition_on_history(_prior(), pc, [_record(pc, (2, 3), False)], distance_model)
    twice = condition_on_history(_prior(), pc, [_record(pc, (2, 3), False, step=0),
                                                _record(pc, (2, 3), False, step=1)],
                                 distance_model)
    assert np.allclose(once.weights, twice.weights)
    assert len(unique_grasps([_record(pc, (2, 3), False), _record(pc, (0, 1), False)])) == 2


def test_all_zero_weights_are_reported_not_divided() -> None:
    pc = _percept()
    b = condition_on_history(_prior(), pc, [_record(pc, (2, 3), False)], lambda r, p, o: 1.0)
    assert b.degenerate and b.stats["history"]["degenerate"]
    assert np.allclose(b.weights, 0.25)


def test_failed_history_without_a_model_is_an_error() -> None:
    pc = _percept()
    with pytest.raises(InputError, match="success model"):
        condition_on_history(_prior(), pc, [_record(pc, (2, 3), False)], None)
    with pytest.raises(InputError, match="not a probability"):
        condition_on_history(_prior(), pc, [_record(pc, (2, 3), False)], lambda r, p, o: 1.5)


def test_estimate_belief_end_to_end_with_history() -> None:
    pc = _percept()
    pc.pair_prob[:] = 0.5
    params = MCMCParams(n_samples=2000, n_ess=200, n_start=20)
    prior = estimate_belief(pc, params=params, seed=5)
    post = estimate_belief(pc, [_record(pc, (2, 3), False)], success_model=distance_model,
                           params=params, seed=5)
    assert np.array_equal(prior.labels, post.labels)
    h = prior.hypotheses.index((2, 3))
    assert post.hypothesis_prob[h] < prior.hypothesis_prob[h]
    assert post.stats["history"]["n_failed"] == 1 and "timings" in post.stats


def test_hypothesis_occlusion_counts_only_outer_boundary() -> None:
    pc = _percept(XS[:3])
    # boundary pixels of patch i touching patch j (last column: no patch); occluding subset
    pc.boundary_pixels = np.array([[0, 10, 0, 30], [10, 0, 10, 20], [0, 10, 0, 30]])
    pc.occluding_pixels = np.array([[0, 5, 0, 0], [0, 0, 10, 0], [0, 0, 0, 15]])
    assert hypothesis_occlusion(pc, [0]) == pytest.approx(5 / 40)
    # {0,1}: the 0-1 border is interior; outer = 0->none 30, 1->2 10, 1->none 20; occluding 10
    assert hypothesis_occlusion(pc, (0, 1)) == pytest.approx(10 / 60)
    assert hypothesis_occlusion(pc, (0, 1, 2)) == pytest.approx(15 / 80)
    with pytest.raises(InputError):
        hypothesis_occlusion(pc, [5])
    pc.boundary_pixels = None  # fallback: pixel-weighted patch occlusion
    pc.patches[0].occlusion = 0.5
    assert hypothesis_occlusion(pc, (0, 1)) == pytest.approx(0.25)
