"""The floating gripper: isolated objects are grasped, composites lift whole, clutter reports lifts."""

from __future__ import annotations

import numpy as np
import pytest

from objcomp_replay.errors import InputError
from objcomp_replay.sim import CameraConfig, ObjectSpec, PartSpec, SceneSpec, SimWorld, load_scene, load_suite
from objcomp_replay.evaluation.grasp_trials import ground_truth_grasp
from tests.test_sim_scene import backproject


def isolated_objects(n: int, seed: int = 0) -> list[ObjectSpec]:
    """A fixed draw of ``n`` objects from the search suite, kinds taken in turn."""
    by_kind: dict[str, list[ObjectSpec]] = {}
    for scene in load_suite("search-v1"):
        for o in scene.objects:
            by_kind.setdefault(o.kind, []).append(o)
    rng = np.random.default_rng(seed)
    kinds = sorted(by_kind)
    return [by_kind[kinds[k % len(kinds)]][int(rng.integers(len(by_kind[kinds[k % len(kinds)]])))]
            for k in range(n)]


def grasp_isolated(obj: ObjectSpec, k: int) -> bool:
    spec = SceneSpec("isolated", k, "search", 100 + k, [obj], drop_radius=0.1)
    with SimWorld(spec, camera=CameraConfig(320, 240), seed=k) as world:
        (body,) = world.objects
        pos, yaw, opening = ground_truth_grasp(world.render(), body)
        ex = world.execute_grasp(pos, yaw, opening, "green_box")
        return ex.success and ex.lifted_bodies == [body] and world.location(body) == "green_box"


def test_isolated_objects_are_grasped_90_percent_of_20():
    objs = isolated_objects(20)
    assert {o.kind for o in objs} == {"brick", "composite", "cylinder", "mesh"}
    assert sum(grasp_isolated(o, k) for k, o in enumerate(objs)) >= 18


@pytest.mark.slow
def test_isolated_objects_are_grasped_90_percent_of_100():
    objs = isolated_objects(100, seed=1)
    assert sum(grasp_isolated(o, 1000 + k) for k, o in enumerate(objs)) >= 90


def test_grasping_one_part_of_a_composite_lifts_the_whole_composite():
    comp = ObjectSpec(kind="composite", name="c", parts=[
        PartSpec("2x1", "red"), PartSpec("2x1", "blue", offset=(0.032, 0.0, 0.0)),
        PartSpec("2x1", "yellow", offset=(0.064, 0.0, 0.0))])
    spec = SceneSpec("test", 0, "search", 3, [comp], drop_radius=0.05)
    with SimWorld(spec, seed=0) as world:
        (body,) = world.objects
        f = world.render()
        pts = backproject(f)
        # grasp the end brick (part 2, yellow) only, across its narrow side
        sel = (f.gt_body == body) & (f.gt_part == 2)
        assert sel.sum() > 30
        xy = pts[sel][:, :2]
        centre = xy.mean(axis=0)
        _, vecs = np.linalg.eigh(np.cov((xy - centre).T))
        axis = vecs[:, 0]
        before = world.body_pose(body)[0]
        ex = world.execute_grasp([centre[0], centre[1], float(pts[sel][:, 2].mean())],
                                 float(np.arctan2(axis[1], axis[0])), 0.03, "off_table")
        assert ex.success and ex.lifted_bodies == [body] and ex.n_lifted == 1
        assert world.location(body) == "off_table"
        assert np.linalg.norm(world.body_pose(body)[0][:2] - before[:2]) > 0.3
        assert world.on_table() == []


def test_grasp_in_clutter_reports_lifts_and_never_adds_or_removes_bodies():
    with SimWorld(load_scene("clearing-v1", 3), camera=CameraConfig(320, 240), seed=0) as world:
        n_bodies = len(world.snapshot())
        f = world.render()
        target = max(world.on_table(), key=lambda b: world.body_aabb(b)[1][2])
        pos, yaw, opening = ground_truth_grasp(f, target)
        ex = world.execute_grasp(pos, yaw, opening, "off_table")
        assert ex.n_lifted == len(ex.lifted_bodies)
        assert set(ex.placed_bodies) <= set(ex.lifted_bodies)
        assert ex.success == bool(ex.placed_bodies)
        assert target in ex.lifted_bodies
        assert ex.duration_s > 0
        assert len(world.snapshot()) == n_bodies
        assert not set(ex.placed_bodies) & set(world.on_table())


def test_empty_grasp_lifts_nothing():
    with SimWorld(load_scene("search-v1", 0), camera=CameraConfig(320, 240), seed=0) as world:
        before = sorted(world.on_table())
        ex = world.execute_grasp([0.19, -0.19, 0.01], 0.0, 0.03, "red_box")
        assert not ex.success and ex.lifted_bodies == [] and ex.n_lifted == 0
        assert sorted(world.on_table()) == before


def test_bad_grasp_arguments_raise_input_error():
    with SimWorld(load_scene("search-v1", 0), camera=CameraConfig(320, 240), seed=0) as world:
        with pytest.raises(InputError, match="destination"):
            world.execute_grasp([0, 0, 0.01], 0.0, 0.03, "bin")
        with pytest.raises(InputError):
            world.execute_grasp([0, float("nan"), 0.01], 0.0, 0.03, "red_box")
        with pytest.raises(InputError):
            world.execute_grasp([0, 0], 0.0, 0.03, "red_box")


def test_closing_across_the_seam_of_two_touching_bricks_lifts_both():
    bricks = [ObjectSpec(kind="brick", name=f"b{i}", parts=[PartSpec("2x1", c)]) for i, c in enumerate(("red", "blue"))]
    with SimWorld(SceneSpec("test", 0, "clearing", 1, bricks, drop_radius=0.1), seed=0) as world:
        a, b = world.object_ids
        world.set_body_pose(a, [0.0, -0.008, 0.00575], settle=False)
        world.set_body_pose(b, [0.0, 0.008, 0.00575])
        # the closing direction is world y: across both 1.6 cm wide bricks at once
        ex = world.execute_grasp([0.0, 0.0, 0.008], np.pi / 2, 0.032, "off_table")
        assert ex.lifted_bodies == [a, b] and ex.n_lifted == 2 and ex.success
        with pytest.raises(InputError, match="not an object"):
            world.set_body_pose(world.table, [0, 0, 0])


def test_planner_and_simulated_hand_read_one_gripper_spec():
    """Issue 23: the planner's numbers are the simulated hand's numbers (not a copy of them)."""
    from objcomp_replay.planning.manipulation.config import PlannerConfig
    from objcomp_replay.planning.manipulation.gripper import GripperSpec
    from objcomp_replay.sim.gripper import GripperConfig

    hand = GripperConfig()
    assert hand.hand == PlannerConfig().gripper() == GripperSpec()
    assert (hand.max_opening, hand.finger_thickness, hand.open_margin) == (0.09, 0.012, 0.012)
    with SimWorld(load_scene("search-v1", 0), camera=CameraConfig(320, 240), seed=0) as world:
        # the built fingers are as thick as the spec says and open no wider than its maximum
        import pybullet as p
        shape = p.getCollisionShapeData(world.gripper.body, 0, physicsClientId=world.cid)[0]
        assert np.isclose(shape[3][1], hand.finger_thickness)  # box dimensions (full extents)
        world.gripper.set_fingers(1.0, 20.0)
        assert world.gripper.finger_target == hand.max_opening / 2


def _penetration_at_approach(world: SimWorld, position, yaw: float, opening: float) -> list[float]:
    """Execute a grasp; at every teleport of the hand, the deepest overlap with any body (m)."""
    import pybullet as p

    depths: list[float] = []
    hand = world.gripper
    notify = hand._on_reset  # observe the world's own reset hook; the grasp is not altered

    def observe() -> None:
        d = 0.0
        for body in range(p.getNumBodies(physicsClientId=world.cid)):
            if body == hand.body:
                continue
            for c in p.getClosestPoints(hand.body, body, 0.0, physicsClientId=world.cid):
                d = min(d, float(c[8]))
        depths.append(d)
        if notify is not None:
            notify()

    hand._on_reset = observe
    try:
        world.execute_grasp(position, yaw, opening, "off_table")
    finally:
        hand._on_reset = notify
    return depths


def test_the_approach_starts_above_a_tall_occluder_never_inside_it():
    """A brick beside an 18 cm box (a search-v2-like occluder under the hand's palm): the hand must
    appear above the box, not in it (on main it appeared at 0.12 m, 3 cm deep in the box)."""
    tall = ObjectSpec(kind="box", name="tall", dims=(0.05, 0.08, 0.18), color="blue")
    brick = ObjectSpec(kind="brick", name="b", parts=[PartSpec("2x1", "red")])
    spec = SceneSpec("test", 0, "clearing", 1, [tall, brick], drop_radius=0.1)
    with SimWorld(spec, seed=0) as world:
        box, b = world.object_ids
        world.set_body_pose(box, [0.0, 0.06, 0.09], settle=False)
        world.set_body_pose(b, [0.0, 0.0, 0.00575])
        top = world.body_aabb(box)[1][2]
        assert top > 0.175
        # close across the brick's 1.6 cm side along world y: the palm (9 cm + fingers) reaches
        # over the tall box, the fingers do not
        depths = _penetration_at_approach(world, [0.0, 0.0, 0.008], np.pi / 2, 0.016)
        assert depths and min(depths) >= -1e-4, depths
        assert world.location(box) == "table"
        assert abs(world.body_pose(box)[0][2] - 0.09) < 0.005  # the box still stands
