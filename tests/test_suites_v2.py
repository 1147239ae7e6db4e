"""The held-out evaluation suites: size, annotation, no overlap with training, refusal to train."""

from __future__ import annotations

import json

import numpy as np
import pybullet as p
import pytest

from objcomp_replay.cli import main
from objcomp_replay.errors import InputError
from objcomp_replay.sim import CameraConfig, SimWorld, load_scene, load_suite
from objcomp_replay.sim.make_suites import TRAINING_SCENES_DIR, v2_recipe
from objcomp_replay.sim.scene_spec import EVALUATION_SUITES, SCENES_DIR, is_evaluation_suite
from objcomp_replay.sim.settled import stored_scene
from objcomp_replay.sim.visibility import (HIDDEN_VISIBLE_SHARE, alone_px_bound, hidden_masks,
                                          object_masks_alone, scene_visibility)

TRAINING_SUITES = ("clearing-v1", "search-v1", "training-v1")


def _raw(name: str) -> dict:
    folder = TRAINING_SCENES_DIR if name.startswith("training") else SCENES_DIR
    return json.loads((folder / f"{name}.json").read_text())


def _objects_key(scene: dict) -> str:
    return json.dumps(scene["objects"], sort_keys=True)


@pytest.mark.parametrize("name", EVALUATION_SUITES)
def test_evaluation_suites_are_large_and_annotated(name):
    specs = load_suite(name)
    assert len(specs) >= 100
    for spec in specs:
        ann = spec.annotation
        assert ann is not None and spec.drop_seed is not None
        names = {o.name for o in spec.objects}
        assert set(ann["visible_share"]) == names
        share = ann["visible_share"]  # rounded to 3 digits: 0.0996 is stored as 0.1
        assert {n for n, v in share.items() if v < HIDDEN_VISIBLE_SHARE} <= set(ann["hidden"])
        assert set(ann["hidden"]) <= {n for n, v in share.items() if v <= HIDDEN_VISIBLE_SHARE}
        red = {o.name for o in spec.objects if o.fully_red}
        assert set(ann["hidden_fully_red"]) == set(ann["hidden"]) & red


def test_a_third_of_the_search_scenes_hide_a_fully_red_object():
    specs = load_suite("search-v2")
    hiding = sum(bool(s.annotation["hidden_fully_red"]) for s in specs)
    assert hiding >= len(specs) / 3


def test_no_training_scene_occurs_in_an_evaluation_suite():
    train = [s for name in TRAINING_SUITES for s in _raw(name)["scenes"]]
    seeds = {s["seed"] for s in train}
    specs = {_objects_key(s) for s in train}
    for name in EVALUATION_SUITES:
        for s in _raw(name)["scenes"]:
            assert s["seed"] not in seeds, (name, s["index"])
            assert _objects_key(s) not in specs, (name, s["index"])


def test_the_shipped_pair_model_never_saw_an_evaluation_suite():
    meta = json.loads((SCENES_DIR.parent / "models" / "pair_model.meta.json").read_text())
    suites = meta["settings"]["suites"]
    assert suites and not any(is_evaluation_suite(s) for s in suites)


def test_train_pair_model_refuses_evaluation_suites(tmp_path, capsys):
    code = main(["train-pair-model", "--suites", "clearing-v1,search-v2",
                 "--out", str(tmp_path / "m.json")])
    assert code == 2
    assert "search-v2" in capsys.readouterr().err
    assert is_evaluation_suite("clearing-v2") and not is_evaluation_suite("training-v1")


@pytest.mark.parametrize("name,task,base", [("search-v2", "search", 5005),
                                            ("clearing-v2", "clearing", 4004)])
def test_committed_v2_recipes_are_what_the_generator_draws(name, task, base):
    """Every committed recipe is the generator's draw at its recorded attempt (numpy alone, so
    this holds on any machine; which attempt settled was decided once, on the generator's)."""
    committed = _raw(name)
    assert committed["base_seed"] == base
    for scene in committed["scenes"]:
        recipe = {k: v for k, v in scene.items() if k != "annotation"}
        drawn = v2_recipe(task, base, scene["index"], scene["annotation"]["attempt"])
        assert json.loads(json.dumps(drawn)) == recipe, (name, scene["index"])


def _readback(world: SimWorld) -> np.ndarray:
    """Every body's pose and velocity as pybullet holds them now (not the world's cached array)."""
    vals = []
    for b in [*world.object_ids, world.gripper.body]:
        pos, orn = p.getBasePositionAndOrientation(b, physicsClientId=world.cid)
        lin, ang = p.getBaseVelocity(b, physicsClientId=world.cid)
        vals += [*pos, *orn, *lin, *ang]
    return np.array(vals)


#: scenes whose hidden objects differed between the generator's CPU and a second x86-64 CPU when
#: the pile was dropped at run time (issue: search-v2 2, 22, 23, 27, 29, 69, 72, 81), plus the
#: first of each suite: their annotation is re-measured in full (each object rendered alone)
FULLY_REMEASURED = {"search-v2": (0, 2, 22, 23, 27, 29, 69, 72, 81), "clearing-v2": (0, 1)}


@pytest.mark.slow
@pytest.mark.parametrize("name", EVALUATION_SUITES)
def test_every_evaluation_scene_restores_its_stored_state_and_annotation(name):
    """A scene is its settled state: every scene of every evaluation suite starts from the stored
    bits (not a drop here), at rest with every object on the table, and the camera sees in it
    exactly the pixels of every object that the stored annotation counted, so its hidden objects
    are the stored ones on this machine too."""
    specs = load_suite(name)
    assert len(specs) >= 100
    for spec in specs:
        stored = stored_scene(spec)
        assert stored is not None, (name, spec.index)
        ann = stored.annotation
        assert spec.annotation == ann
        with SimWorld(spec, camera=CameraConfig(), seed=0) as world:
            assert world.restored and world.redrops == stored.redrops
            assert world.n_steps == int(stored.state[1])
            body_part = stored.state[4:4 + 13 * (len(world.object_ids) + 1)]
            np.testing.assert_allclose(_readback(world), body_part, rtol=0, atol=1e-15)
            assert world.at_rest() and sorted(world.on_table()) == sorted(world.objects)
            seen = world.render(noise=False).gt_body
            names = {b: world.objects[b].name for b in world.object_ids}
            visible = {names[b]: int(np.count_nonzero(seen == b)) for b in world.object_ids}
            assert visible == ann["visible_px"], (name, spec.index)
            hidden = {n for n, px in visible.items()
                      if (px / ann["alone_px"][n] if ann["alone_px"][n] else 0.0) < HIDDEN_VISIBLE_SHARE}
            assert hidden == set(ann["hidden"]), (name, spec.index)
            # the bound that lets hidden_masks skip rendering an object alone holds for every object
            for b in world.object_ids:
                assert alone_px_bound(world, b) >= ann["alone_px"][names[b]], (name, spec.index, b)
            if spec.index in FULLY_REMEASURED[name]:
                vis = scene_visibility(world)
                assert {v.name: v.alone_px for v in vis} == ann["alone_px"], (name, spec.index)
                assert {v.name for v in vis if v.hidden} == set(ann["hidden"])
                # the fewer renders of hidden_masks give exactly the full measurement's masks
                full = object_masks_alone(world, [v.body_id for v in vis if v.hidden])
                fast = hidden_masks(world)
                assert list(fast) == list(full), (name, spec.index)
                assert all(np.array_equal(fast[b], full[b]) for b in full)


def test_hidden_masks_render_fewer_and_give_the_full_measurements_masks():
    """The model experiment's hidden objects (``hidden_masks``, which skips rendering alone the
    objects its bound proves visible) are the stored annotation's, with exactly the masks that
    rendering every object alone gives, in fewer renders (the quick loop's check; the slow test
    above holds the bound on every evaluation scene)."""
    spec = load_scene("search-v2", 0)  # three hidden objects
    with SimWorld(spec, camera=CameraConfig(), seed=0) as world:
        names = {b: world.objects[b].name for b in world.object_ids}
        before = world.n_renders
        fast = hidden_masks(world)
        renders = world.n_renders - before
        full = object_masks_alone(world, [v.body_id for v in scene_visibility(world) if v.hidden])
    assert {names[b] for b in fast} == set(spec.annotation["hidden"])
    assert list(fast) == list(full) and all(np.array_equal(fast[b], full[b]) for b in full)
    assert renders < 1 + len(world.object_ids)


def test_a_recipe_that_does_not_match_its_stored_state_is_dropped_instead():
    spec = load_scene("search-v2", 3)
    spec.drop_radius = spec.drop_radius + 0.01  # an edited recipe is another scene
    assert stored_scene(spec) is None
    with SimWorld(spec, camera=CameraConfig(), seed=0) as world:
        assert not world.restored


@pytest.mark.slow
def test_a_v2_pile_is_the_same_for_every_episode_seed_and_matches_its_annotation():
    spec = load_scene("search-v2", 1)
    poses = []
    for seed in (0, 7):
        with SimWorld(spec, camera=CameraConfig(), seed=seed) as world:
            assert world.at_rest() and sorted(world.on_table()) == sorted(world.objects)
            poses.append([tuple(world.body_pose(b)[0]) for b in world.object_ids])
            vis = {v.name: round(v.visible_share, 3) for v in scene_visibility(world)}
    assert poses[0] == poses[1]
    assert vis == spec.annotation["visible_share"]


def test_unknown_kinds_and_bad_boxes_are_refused():
    from objcomp_replay.sim.scene_spec import ObjectSpec

    with pytest.raises(InputError, match="dims"):
        ObjectSpec.from_dict({"kind": "box", "color": "red", "dims": [0.1, 0.0, 0.1]})
    with pytest.raises(InputError, match="radius"):
        ObjectSpec.from_dict({"kind": "cup", "color": "red"})
