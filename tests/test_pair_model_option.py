"""``--pair-model PATH`` wherever perception runs (issue 26, item 6), recorded so verify re-runs it.

The model used here is the shipped simulation model with another Platt calibration: a real model
file (the format train-pair-model writes) whose probabilities differ from the shipped one's.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from objcomp_replay.cli import main
from objcomp_replay.perception.config import DEFAULT_PAIR_MODEL, DEFAULT_REAL_PAIR_MODEL


def _one_error(capsys, code: int) -> str:
    cap = capsys.readouterr()
    assert code == 2 and "Traceback" not in cap.err, cap.err
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    return lines[0]


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("pair_models")
    out = {}
    for name, src in (("sim", DEFAULT_PAIR_MODEL), ("real", DEFAULT_REAL_PAIR_MODEL)):
        doc = json.loads(src.read_text())
        doc["calibration"] = {"a": doc["calibration"]["a"] * 0.4,
                              "b": doc["calibration"]["b"] + 1.0}
        out[name] = root / f"recalibrated_{name}.json"
        out[name].write_text(json.dumps(doc))
    out["junk"] = root / "junk.json"
    out["junk"].write_text('{"format": "something else"}')
    out["root"] = root
    return out


@pytest.fixture(scope="module")
def episode(models, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pm_episode")
    assert main(["simulate", "--task", "search", "--method", "max-utility", "--suite",
                 "search-v1", "--scenes", "1", "--max-steps", "1", "--resolution", "320x240",
                 "--no-rrd", "--quiet", "--pair-model", str(models["sim"]), "--out",
                 str(out)]) == 0
    (path,) = sorted(out.glob("*.mcap"))
    return path


def test_simulate_records_the_model_and_perceives_with_it(episode, models):
    from objcomp_replay.episode.pair_model_choice import PAIR_MODEL_KEY, SHA_KEY, file_sha256
    from objcomp_replay.perception import perceive
    from objcomp_replay.replay.reader import EpisodeReader

    reader = EpisodeReader(episode)
    assert reader.config.perception[PAIR_MODEL_KEY] == str(models["sim"].resolve())
    assert reader.config.perception[SHA_KEY] == file_sha256(models["sim"])
    (record,) = list(reader.steps())
    f = record.frame
    shipped = perceive(f.rgb, f.depth, f.K, f.T_world_camera)
    assert record.percept.n_patches == shipped.n_patches  # the same segmentation ...
    assert len(record.percept.edges) and not np.allclose(record.percept.pair_prob,
                                                         shipped.pair_prob)  # ... other scores


def test_verify_uses_the_recorded_model_and_names_a_missing_one(episode, models, capsys,
                                                                tmp_path):
    assert main(["verify", str(episode), "--quiet"]) == 0
    capsys.readouterr()
    moved = tmp_path / "elsewhere.json"
    shutil.move(models["sim"], moved)
    try:
        line = _one_error(capsys, main(["verify", str(episode), "--quiet"]))
        assert "--pair-model" in line and "recalibrated_sim.json" in line
        assert main(["verify", str(episode), "--quiet", "--pair-model", str(moved)]) == 0
        capsys.readouterr()
        line = _one_error(capsys, main(["verify", str(episode), "--quiet", "--pair-model",
                                        str(DEFAULT_PAIR_MODEL)]))
        assert "is not the pair model the episode was perceived with" in line
    finally:
        shutil.move(moved, models["sim"])


def test_counterfactual_resamples_with_another_model(episode, models, capsys, tmp_path):
    line = _one_error(capsys, main(["counterfactual", str(episode), "--step", "0",
                                    "--pair-model", str(models["sim"])]))
    assert "--resample-belief" in line
    table = tmp_path / "cf.csv"
    assert main(["counterfactual", str(episode), "--methods", "max-utility",
                 "--resample-belief", "--n-samples", "300", "--pair-model",
                 str(DEFAULT_PAIR_MODEL), "--out", str(table)]) == 0
    import pandas as pd

    rows = pd.read_csv(table)
    assert list(rows["belief_source"]) == ["resampled"]


@pytest.mark.parametrize("command", [
    lambda m: ["simulate", "--task", "search", "--method", "pomdp", "--out",
               str(m["root"] / "never"), "--pair-model", str(m["junk"])],
    lambda m: ["perceive", "--suite", "search-v1", "--png", str(m["root"] / "p.png"),
               "--pair-model", str(m["root"] / "missing.json")],
    lambda m: ["import-bag", str(m["junk"]), "--rgb", "a", "--depth", "b", "--info", "c",
               "--out", str(m["root"] / "i.mcap"), "--pair-model", str(m["root"])],
], ids=["simulate junk model", "perceive missing model", "import-bag folder as model"])
def test_a_bad_pair_model_is_refused_before_any_work(models, capsys, command):
    line = _one_error(capsys, main(command(models)))
    assert "argument --pair-model: " in line
    assert not (models["root"] / "never").exists() and not (models["root"] / "p.png").exists()


def test_perceive_with_a_pair_model_changes_the_probabilities(models, capsys, tmp_path):
    outs = []
    for extra in ([], ["--pair-model", str(models["sim"])]):
        assert main(["perceive", "--suite", "search-v1", "--index", "1",
                     "--png", str(tmp_path / f"p{len(extra)}.png"), *extra]) == 0
        outs.append(capsys.readouterr().out)
    assert outs[0].split(",")[0] == outs[1].split(",")[0]  # the same patches ...
    probability = [out.split("(P = ")[1].split(")")[0] for out in outs]
    assert probability[0] != probability[1], outs  # ... another belief from other pair scores


def test_import_bag_records_the_model(shared_data, models, tmp_path):
    from objcomp_replay.episode.pair_model_choice import SHA_KEY, file_sha256
    from objcomp_replay.replay.reader import EpisodeReader

    out = tmp_path / "real.mcap"
    assert main(["import-bag", str(shared_data / "rosbags" / "osd_rgbd_2frames.bag"), "--rgb",
                 "/camera/rgb/image_raw", "--depth", "/camera/depth_registered/image_raw",
                 "--info", "/camera/rgb/camera_info", "--max-frames", "1", "--samples", "200",
                 "--no-table", "--quiet", "--pair-model", str(models["real"]), "--out",
                 str(out)]) == 0
    assert EpisodeReader(out).config.perception[SHA_KEY] == file_sha256(models["real"])
    assert main(["verify", str(out), "--quiet"]) == 0
