"""The training-only suite (household boxes and cylinders, printed textures) and its CLI options."""

from __future__ import annotations

import json

import numpy as np
import pytest

from objcomp_replay.cli import main
from objcomp_replay.errors import InputError
from objcomp_replay.perception.config import PerceptionConfig
from objcomp_replay.evaluation.training_pairs import collect_sim_pairs, load_training_suite
from objcomp_replay.perception.training import PairDataset, TrainingSettings
from objcomp_replay.sim import CameraConfig, SimWorld, available_suites
from objcomp_replay.sim.household_textures import apply_packaging_textures, is_household, packaging_texture
from objcomp_replay.sim.make_suites import TRAINING_SCENES_DIR, make_training_suite


def test_committed_training_suite_starts_with_what_the_generator_writes():
    committed = json.loads((TRAINING_SCENES_DIR / "training-v1.json").read_text())
    fresh = make_training_suite(3)  # every draw is checked by a drop, so only the first few here
    assert json.loads(json.dumps(fresh["scenes"])) == committed["scenes"][:3]
    assert len(committed["scenes"]) == 60


def test_training_suite_holds_household_objects_and_stays_out_of_the_published_suites():
    assert "training-v1" not in available_suites()  # demos and benchmarks iterate those
    specs = load_training_suite("training-v1")
    for spec in specs:
        big = [o for o in spec.objects if (o.kind == "mesh" and o.mesh.startswith(("box_", "bar_")))
               or (o.kind == "cylinder" and o.radius >= 0.025)]
        assert 2 <= len(big) <= 5
        assert all(o.height >= 0.06 for o in big if o.kind == "cylinder")
    assert len(load_training_suite("clearing-v1")) == 60  # published suites resolve as before
    with pytest.raises(InputError, match="training-v1"):
        load_training_suite("nope")


def test_packaging_textures_are_seeded_and_paint_only_household_objects():
    a = packaging_texture(np.random.default_rng(3))
    assert np.array_equal(a, packaging_texture(np.random.default_rng(3)))
    assert len(np.unique(a.reshape(-1, 3), axis=0)) >= 2
    spec = load_training_suite("training-v1")[0]
    with SimWorld(spec, camera=CameraConfig(320, 240), seed=0) as world:
        plain = world.render(noise=False)
        n = apply_packaging_textures(world, np.random.default_rng(0))
        printed = world.render(noise=False)
        household = [b for b, info in world.objects.items() if is_household(info)]
    assert n == len(household) >= 2
    assert np.array_equal(plain.gt_body, printed.gt_body) and np.array_equal(plain.depth, printed.depth)
    for body in world.objects:
        mask = plain.gt_body == body
        changed = not np.array_equal(plain.rgb[mask], printed.rgb[mask])
        assert changed == (body in household), body
        if changed:  # a print is several colours, a flat face is a few shades
            assert len(np.unique(printed.rgb[mask], axis=0)) > len(np.unique(plain.rgb[mask], axis=0))


def test_textured_training_scenes_give_same_object_pairs():
    settings = TrainingSettings(suites=("training-v1",), scenes_per_suite=2, noise_modes=(False,),
                                width=320, height=240, textured_suites=("training-v1",))
    data = collect_sim_pairs(settings, PerceptionConfig())
    assert data.X.shape[0] == len(data.y) > 20 and data.y.any()
    assert set(np.unique(data.scene).tolist()) == {0, 1}


def test_train_command_rejects_bad_suite_options(tmp_path, capsys):
    out = str(tmp_path / "m.json")
    assert main(["train-pair-model", "--suites", "clearing-v1", "--textured-suites", "training-v1",
                 "--out", out, "--quiet"]) == 2
    assert "not among --suites" in capsys.readouterr().err
    assert main(["train-pair-model", "--suites", "training-v1", "--scenes", "51", "--out", out]) == 2
    assert main(["train-pair-model", "--suites", "nope", "--out", out]) == 2
    assert main(["train-pair-model", "--suite-weights", "1,x", "--out", out]) == 2
    assert main(["train-pair-model", "--suite-weights", "1,1,1", "--out", out]) == 2
    assert "one positive weight per suite" in capsys.readouterr().err


def test_suite_weights_set_each_suites_total_weight():
    suite = np.array([0] * 30 + [1] * 10 + [2] * 60)
    data = PairDataset(np.zeros((100, 1)), np.zeros(100, bool), np.arange(100) % 7, {}, suite)
    w = data.weights((1.0, 1.0, 0.5))
    assert w.mean() == pytest.approx(1.0)
    assert [w[suite == k].sum() for k in range(3)] == pytest.approx([40.0, 40.0, 20.0])
    assert data.weights(()) is None
    assert PairDataset(data.X, data.y, data.scene).weights((1.0, 1.0, 1.0)) is None
    with pytest.raises(ValueError, match="one positive number per suite"):
        data.weights((1.0, 1.0))


def test_settings_added_later_are_written_only_when_set(tmp_path):
    from objcomp_replay.perception.config import DEFAULT_PAIR_MODEL
    from objcomp_replay.perception.pair_features import FEATURE_NAMES
    from objcomp_replay.perception.pair_model import load_pair_model
    from objcomp_replay.perception.training import save_pair_model

    model = load_pair_model(DEFAULT_PAIR_MODEL, FEATURE_NAMES)
    path, meta = save_pair_model(model, tmp_path / "a.json", TrainingSettings(), {})
    assert "textured_suites" not in json.loads(meta.read_text())["settings"]
    path, meta = save_pair_model(model, tmp_path / "b.json",
                                 TrainingSettings(textured_suites=("training-v1",)), {})
    assert json.loads(meta.read_text())["settings"]["textured_suites"] == ["training-v1"]
