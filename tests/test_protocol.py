"""The paper's protocol: episode ends, the clearing reward, candidate graph, hidden P(red)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from objcomp_replay.belief import hallucinate
from objcomp_replay.belief.composition import make_belief
from objcomp_replay.belief.hallucination import visible_red_fraction
from objcomp_replay.belief.synthetic import box_patch, percept_from
from objcomp_replay.perception.boundaries import BoundaryStats
from objcomp_replay.perception.candidates import candidate_edges, occluder_occluded_pairs
from objcomp_replay.perception.config import PerceptionConfig
from objcomp_replay.sim import ObjectSpec, PartSpec, SceneSpec, SimWorld
from objcomp_replay.tasks import OBSERVABLY_EMPTY, get_task
from objcomp_replay.types import GraspExecution


def _scene(objects, task="clearing"):
    return SceneSpec(suite="test", index=0, task=task, seed=1, objects=objects, drop_radius=0.05)


def test_clearing_pays_one_per_successful_move_however_many_bodies_came_along():
    objects = [ObjectSpec(kind="brick", name=f"b{i}", parts=[PartSpec("2x1", c)])
               for i, c in enumerate(("green", "yellow", "blue"))]
    with SimWorld(_scene(objects), seed=0) as world:
        a, b, c = world.object_ids
        for k, body in enumerate((a, b)):  # both taken off the table by one (multi-lift) move
            world.set_body_pose(body, [0.62, 0.1 * k, -0.6], settle=False)
        assert get_task("clearing").reward(GraspExecution(True, [a, b], "off_table"), world) == 1.0
        # a "success" that left everything on the table earns nothing
        assert get_task("clearing").reward(GraspExecution(True, [c], "off_table"), world) == 0.0
        assert get_task("clearing").reward(GraspExecution(False, [a], "off_table"), world) == 0.0


def test_the_end_rule_reads_only_what_the_robot_observes():
    from objcomp_replay.tasks import TASK_OBJECTS

    for task in TASK_OBJECTS.values():  # no world argument: hidden truth cannot reach the rule
        assert list(inspect.signature(task.finished).parameters) == ["decision"]
        assert list(inspect.signature(task.over_before_deciding).parameters) == ["percept"]


def test_an_observably_empty_table_ends_the_episode_before_any_decision(tmp_path, monkeypatch):
    from objcomp_replay.sim import runner

    monkeypatch.setattr(runner, "load_scene", lambda suite, index: _scene([], "search"))
    config = runner.make_config("search", "max-utility", 0, 0, suite="search-v2", max_steps=3)
    result = runner.run_episode(config, tmp_path, rrd=False)
    assert result.steps == 0 and result.stop_reason == OBSERVABLY_EMPTY
    assert result.total_reward == 0.0


def _stats(occluding: np.ndarray, touching_px: np.ndarray) -> BoundaryStats:
    n = occluding.shape[0]
    pad = np.zeros((n, 1), np.int64)
    occ = np.hstack([occluding, pad]).astype(np.int64)
    cont = np.hstack([touching_px, pad]).astype(np.int64)
    return BoundaryStats(boundary_pixels=occ + cont, occluding_pixels=occ,
                         continuous_pixels=cont, depth_gap_sum=np.zeros_like(occ, np.float64))


def test_an_occluder_and_the_patch_it_occludes_are_candidates():
    # patch 1 lies in front of patch 0 along 10 boundary pixels; 2 touches 1; 3 is alone
    occ = np.zeros((4, 4), np.int64)
    occ[0, 1] = 10
    cont = np.zeros((4, 4), np.int64)
    cont[1, 2] = cont[2, 1] = 8
    stats = _stats(occ, cont)
    touching = np.zeros((4, 4), bool)
    touching[1, 2] = touching[2, 1] = True
    cfg = PerceptionConfig()
    pairs = occluder_occluded_pairs(stats, touching, cfg)
    assert pairs[0, 1] and pairs[1, 0] and pairs.sum() == 2
    edges = candidate_edges(stats, touching, np.zeros((4, 4), bool), cfg)
    assert edges.tolist() == [[0, 1], [1, 2]]
    off = PerceptionConfig(occluder_occluded_candidates=False)
    assert candidate_edges(stats, touching, np.zeros((4, 4), bool), off).tolist() == [[1, 2]]
    occ[0, 1] = cfg.min_occluder_px - 1  # too short a shared boundary
    assert not occluder_occluded_pairs(_stats(occ, cont), touching, cfg).any()


def test_hidden_p_red_is_the_fraction_of_visible_red_objects_scaled_into_02_08():
    rng = np.random.default_rng(0)
    patches = [box_patch(i, np.array([0.03 * i, 0.0, 0.02]), 0.02, rng, p_red=r)
               for i, r in enumerate((1.0, 1.0, 0.0, 0.0))]
    pc = percept_from(patches, np.full((4, 4), 0.5), np.zeros((0, 2), np.int64))
    # composition A: four objects, two red (fraction 1/2); B: {0,1} red, {2,3} not (1/2);
    # C: {0,2} and {1,3}, both half red (a red and a non-red patch: not red all over, 0)
    belief = make_belief(np.array([[0, 1, 2, 3], [0, 0, 1, 1], [0, 1, 0, 1]]),
                         np.array([0.5, 0.25, 0.25]), stats=None, seed=0)
    assert visible_red_fraction(belief, pc) == pytest.approx(0.5 * 0.5 + 0.25 * 0.5 + 0.25 * 0.0)
    h = hallucinate(belief, pc)
    assert h.hidden_p_red == pytest.approx(0.2 + 0.6 * 0.375)
    assert h.stats["hallucination"]["visible_red_fraction"] == pytest.approx(0.375)
