"""Grasp geometry, grasp quality, success probability and the restricted action set."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from objcomp_replay.belief.occlusion import hypothesis_occlusion
from objcomp_replay.errors import InputError
from objcomp_replay.planning.manipulation.action_set import restrict_action_set
from objcomp_replay.planning.manipulation.config import PlannerConfig
from objcomp_replay.planning.manipulation.grasps import blocking_points, grasp_feasible, top_down_grasp
from objcomp_replay.planning.manipulation.gripper import GripperSpec
from objcomp_replay.planning.manipulation.hypotheses import build_hypothesis_table, hypothesis_occlusions
from objcomp_replay.planning.manipulation.quality import grasp_quality
from objcomp_replay.planning.manipulation.success import (HistorySuccessModel, SuccessParams, occlusion_factor,
                                             repeats_failed_grasp, success_probability)
from objcomp_replay.planning.manipulation.synthetic import BoxPatch, make_belief, make_percept
from objcomp_replay.types import GraspRecord


def box_points(length: float, width: float, height: float, yaw: float = 0.0,
               centre=(0.0, 0.0), n: int = 1500, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    local = np.c_[rng.uniform(-length / 2, length / 2, n), rng.uniform(-width / 2, width / 2, n)]
    c, s = np.cos(yaw), np.sin(yaw)
    xy = local @ np.array([[c, s], [-s, c]]) + np.asarray(centre)
    return np.c_[xy, rng.uniform(0.8 * height, height, n)]


def shifted(grasp, dx: float, dy: float = 0.0):
    d = np.array([dx, dy, 0.0])
    return dataclasses.replace(grasp, hypothesis=(), position=grasp.position + d,
                               contacts=grasp.contacts + d)


@pytest.mark.parametrize("yaw", [0.0, 0.5, 1.2, -0.9])
def test_long_box_closes_across_its_width(yaw: float) -> None:
    geo = top_down_grasp(box_points(0.12, 0.03, 0.04, yaw=yaw, centre=(0.05, -0.02)), (3,))
    g = geo.grasp
    width_dir = yaw + np.pi / 2
    assert abs((g.yaw - width_dir + np.pi / 2) % np.pi - np.pi / 2) < 0.05
    assert 0.025 < g.opening <= 0.031
    assert np.allclose(g.position[:2], [0.05, -0.02], atol=0.004)
    assert -np.pi / 2 < g.yaw <= np.pi / 2
    assert g.top_z == pytest.approx(0.04, abs=1e-3) and g.hypothesis == (3,)
    assert grasp_feasible(g, np.zeros((0, 3)), GripperSpec())


def test_uniform_density_keeps_the_centroid_of_the_shape() -> None:
    pts = box_points(0.08, 0.03, 0.03)
    dense_half = pts[pts[:, 0] > 0.02]
    geo = top_down_grasp(np.concatenate([pts] + [dense_half] * 8), ())
    assert abs(geo.grasp.position[0]) < 0.004  # the raw mean would be pulled to x ~ 0.02
    assert np.concatenate([pts] + [dense_half] * 8)[:, 0].mean() > 0.015


def test_too_wide_and_blocked_grasps_are_infeasible() -> None:
    gripper = GripperSpec()
    wide = top_down_grasp(box_points(0.14, 0.11, 0.03), ()).grasp
    assert wide.opening > gripper.max_opening and not grasp_feasible(wide, np.zeros((0, 3)), gripper)
    g = top_down_grasp(box_points(0.10, 0.03, 0.03), ()).grasp
    contact = g.contacts[np.argmax(g.contacts[:, 1])]
    above = box_points(0.02, 0.02, 0.06, centre=(contact[0], contact[1] + 0.008), n=200)
    lower = above.copy()
    lower[:, 2] = 0.01
    assert blocking_points(g, above, gripper).any() and not grasp_feasible(g, above, gripper)
    assert grasp_feasible(g, lower, gripper)  # lower than the contact: not in the way up


def test_blocked_contact_gives_zero_success_until_the_blocker_is_gone() -> None:
    boxes = [BoxPatch(-0.04, -0.015, 0.04, 0.015, 0.03),  # bottom object
             BoxPatch(-0.01, 0.005, 0.01, 0.03, 0.07)]  # taller object over one contact
    pc = make_percept(boxes)
    table = build_hypothesis_table(pc, make_belief([[0, 1]]))
    s = table.root_success()
    assert table.blockers[0, 1] and not table.blockers[1].any()
    assert s[0].max() == 0.0 and s[1, 1] > 0.5


def test_quality_is_one_at_own_centroid_and_falls_to_zero_at_the_boundary() -> None:
    geo = top_down_grasp(box_points(0.10, 0.03, 0.03), (0,))
    assert grasp_quality(geo.grasp, geo) == 1.0
    q = [grasp_quality(shifted(geo.grasp, dx), geo) for dx in (0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.07)]
    assert q[0] > 0.95
    assert all(a >= b - 1e-9 for a, b in zip(q, q[1:]))
    assert q[3] < 0.5 and q[-2] < 0.05 and q[-1] == 0.0
    assert grasp_quality(shifted(geo.grasp, 0.0, 0.2), geo) == 0.0  # line misses X entirely


def test_quality_between_part_and_whole() -> None:
    whole = box_points(0.10, 0.03, 0.03)
    part = whole[whole[:, 0] < -0.01]
    g_whole, g_part = top_down_grasp(whole, (0, 1)), top_down_grasp(part, (0,))
    q = grasp_quality(g_part.grasp, g_whole)
    assert 0.0 < q < 0.8  # the part's grasp lands off the whole's centre
    assert grasp_quality(g_whole.grasp, g_part) < 0.2  # the whole's centre is near the part's edge


def test_bad_points_raise() -> None:
    with pytest.raises(InputError):
        top_down_grasp(np.zeros((0, 3)))
    with pytest.raises(InputError):
        top_down_grasp(np.array([[0.0, np.nan, 0.0]]))


def test_success_model_and_history_rule() -> None:
    params = SuccessParams()
    assert occlusion_factor(0.0, params) == pytest.approx(params.p_max)
    assert occlusion_factor(1.0, params) < occlusion_factor(0.5, params) < occlusion_factor(0.0, params)
    pts = box_points(0.08, 0.03, 0.03)
    g = top_down_grasp(pts, (0,)).grasp
    rec = GraspRecord(step=0, grasp=g, success=False, target_points=pts, occlusion=0.2)
    model = HistorySuccessModel()
    same = model(rec, pts, 0.0)
    assert same == pytest.approx(params.p_max, rel=0.05)
    assert model(rec, pts, 0.6) < same
    assert model(rec, box_points(0.08, 0.03, 0.03, centre=(0.3, 0.3)), 0.0) == 0.0
    assert repeats_failed_grasp(g, 0.22, [rec], params)
    assert not repeats_failed_grasp(g, 0.5, [rec], params)  # occlusion changed: may succeed now
    assert not repeats_failed_grasp(shifted(g, 0.05), 0.2, [rec], params)
    ok = dataclasses.replace(rec, success=True)
    assert not repeats_failed_grasp(g, 0.2, [ok], params)


def test_failed_history_zeroes_the_repeated_grasp_in_the_table() -> None:
    pc = make_percept([BoxPatch(-0.04, -0.015, 0.04, 0.015, 0.03), BoxPatch(0.1, 0.0, 0.13, 0.03, 0.03)])
    belief = make_belief([[0, 1]])
    table = build_hypothesis_table(pc, belief)
    g = table.geometry[0].grasp
    rec = GraspRecord(step=0, grasp=g, success=False, target_points=pc.patches[0].points,
                      occlusion=float(table.occlusion[0]))
    again = build_hypothesis_table(pc, belief, [rec])
    assert again.repeat[0] and not again.repeat[1]
    assert again.root_success()[0].max() == 0.0 and again.root_success()[1, 1] > 0


def test_occlusion_and_its_drop_from_boundary_counts() -> None:
    pc = make_percept([BoxPatch(0.0, 0.0, 0.04, 0.04, 0.02), BoxPatch(0.04, 0.0, 0.08, 0.04, 0.05)])
    occ, drop = hypothesis_occlusions(pc, [(0,), (1,), (0, 1)])
    assert occ[0] == pytest.approx(0.25) and occ[1] == 0.0 and occ[2] == 0.0
    assert drop[0, 1] == pytest.approx(0.25) and drop[1, 0] == 0.0
    # the planner's occlusions are the belief module's definition (one implementation)
    for h, o in zip([(0,), (1,), (0, 1)], occ):
        assert hypothesis_occlusion(pc, h) == pytest.approx(o)


def test_restricted_action_set_greedy_coverage() -> None:
    # grasp 2 covers hypotheses 0 and 1 reasonably; 0 and 1 each cover one well
    success = np.array([[0.9, 0.0, 0.0], [0.0, 0.9, 0.0], [0.6, 0.6, 0.0], [0.0, 0.0, 0.3]])
    prob = np.array([0.5, 0.5, 1.0])
    one = restrict_action_set(success, prob, 1)
    assert one.grasps == [2] and one.value == pytest.approx(0.6)
    full = restrict_action_set(success, prob, 10)
    assert sorted(full.grasps) == [0, 1, 2, 3] and full.ratio == pytest.approx(1.0)
    two = restrict_action_set(success, prob, 2)
    assert two.grasps == [2, 3] and 0 < two.ratio < 1
    assert two.value == pytest.approx(0.9) and full.full_value == pytest.approx(1.2)
    with pytest.raises(InputError):
        restrict_action_set(success, prob[:2], 2)


def test_planner_config_round_trips_through_asdict() -> None:
    cfg = PlannerConfig(horizon=3, max_grasps=5)
    assert PlannerConfig(**dataclasses.asdict(cfg)) == cfg
    with pytest.raises(InputError):
        PlannerConfig(horizon=0)


def test_quality_exponent_is_recorded_and_old_recordings_keep_theirs() -> None:
    """A new episode records the exponent it plans with; a recording made before the field
    existed (its planner dict lacks it, or records no planner) is rebuilt with the legacy
    exponent 1, the model it was planned with."""
    from objcomp_replay.planning.manipulation.success import (LEGACY_QUALITY_EXPONENT,
                                                              QUALITY_EXPONENT)

    recorded = dataclasses.asdict(PlannerConfig())
    assert recorded["quality_exponent"] == QUALITY_EXPONENT
    assert PlannerConfig.from_record(recorded) == PlannerConfig()
    old = {k: v for k, v in recorded.items() if k != "quality_exponent"}
    assert PlannerConfig.from_record(old).quality_exponent == LEGACY_QUALITY_EXPONENT == 1.0
    assert PlannerConfig.from_record({}).success().quality_exponent == 1.0
    assert PlannerConfig.from_record({**old, "quality_exponent": 0.3}).success().quality_exponent == 0.3
    with pytest.raises(InputError):
        SuccessParams(quality_exponent=0.0)  # quality 0 must not succeed (0 ** 0 = 1)


def test_quality_exponent_in_the_tables_and_the_formula() -> None:
    """Exponent 1 is the old model bit for bit; a smaller one raises a partial fit's success
    and leaves a perfect fit's, in ``success_probability`` and in ``root_success`` alike."""
    q = np.array([0.0, 0.25, 0.6, 1.0])
    legacy = SuccessParams(quality_exponent=1.0)
    assert np.array_equal(success_probability(q, 0.3, legacy), q * occlusion_factor(0.3, legacy))
    soft = SuccessParams(quality_exponent=0.5)
    got = success_probability(q, 0.3, soft)
    assert got[0] == 0.0 and got[3] == success_probability(1.0, 0.3, legacy)
    assert np.allclose(got, np.sqrt(q) * occlusion_factor(0.3, legacy))
    pc = make_percept([BoxPatch(-0.04, -0.015, 0.0, 0.015, 0.03), BoxPatch(0.0, -0.015, 0.04, 0.015, 0.03)])
    belief = make_belief([[0, 1], [0, 0]])
    tables = {e: build_hypothesis_table(pc, belief, config=PlannerConfig(quality_exponent=e))
              for e in (1.0, 0.5)}
    q1 = tables[1.0].quality
    partial = (q1 > 0) & (q1 < 1)
    assert partial.any()
    r1, r5 = tables[1.0].root_success(), tables[0.5].root_success()
    assert np.all(r5[partial] > r1[partial]) and np.array_equal(r5[q1 == 1.0], r1[q1 == 1.0])
