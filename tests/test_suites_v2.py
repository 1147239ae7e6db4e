"""The held-out evaluation suites: size, annotation, no overlap with training, refusal to train."""

from __future__ import annotations

import json

import pytest

from objcomp_replay.cli import main
from objcomp_replay.errors import InputError
from objcomp_replay.sim import CameraConfig, SimWorld, load_scene, load_suite
from objcomp_replay.sim.make_suites import TRAINING_SCENES_DIR, v2_scene
from objcomp_replay.sim.scene_spec import EVALUATION_SUITES, SCENES_DIR, is_evaluation_suite
from objcomp_replay.sim.visibility import HIDDEN_VISIBLE_SHARE, scene_visibility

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
def test_committed_v2_scenes_are_what_the_generator_writes(name, task, base):
    committed = _raw(name)
    assert committed["base_seed"] == base
    assert json.loads(json.dumps(v2_scene(name, task, base, 0))) == committed["scenes"][0]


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
