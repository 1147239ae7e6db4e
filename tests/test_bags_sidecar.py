"""The outcomes sidecar, the camera pose file and the ground-truth scoring of beliefs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from objcomp_replay.bags import load_camera_pose, load_sidecar
from objcomp_replay.evaluation.labels import patch_truth, score_belief
from objcomp_replay.evaluation.labels import PatchTruth, canonical
from objcomp_replay.bags.sidecar import MOVED_AUTO, assign_steps
from objcomp_replay.errors import InputError
from objcomp_replay.types import Belief


def _json(tmp_path: Path, rows: object, name: str = "out.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(rows))
    return p


GOOD = {"format": "objcomp-outcomes", "version": 1, "grasps": [
    {"step": 0, "position": [0.01, -0.02, 0.05], "yaw": 0.5, "opening": 0.06, "success": True,
     "moved": "auto"},
    {"stamp": 101.0, "position": [0.1, 0.0, 0.04], "yaw": 0.0, "opening": 0.05, "success": False,
     "destination": "green_box", "moved": None, "reward": -0.5},
    {"step": 3, "stamp": 101.5, "x": 0.0, "y": 0.0, "z": 0.03, "yaw": 1.0, "opening": 0.04,
     "success": "yes", "moved": [[10, 20], [11, 21]]},
]}


def test_json_sidecar_rows_and_grasps(tmp_path: Path) -> None:
    rows = load_sidecar(_json(tmp_path, GOOD))
    assert [r.row for r in rows] == [1, 2, 3]
    a, b, c = rows
    assert a.moved == MOVED_AUTO and a.outcome_reward() == 1.0 and a.destination == "off_table"
    assert b.moved is None and b.outcome_reward() == -0.5 and not b.success
    np.testing.assert_array_equal(c.moved, [[10, 20], [11, 21]])
    g = a.grasp()
    np.testing.assert_allclose(np.linalg.norm(g.contacts[1] - g.contacts[0]), 0.06)
    np.testing.assert_allclose(g.contacts.mean(axis=0), a.position)
    direction = (g.contacts[1] - g.contacts[0]) / 0.06
    np.testing.assert_allclose(direction, [np.cos(0.5), np.sin(0.5), 0.0])
    assert g.top_z == pytest.approx(0.05)
    # a bare list is accepted too
    assert len(load_sidecar(_json(tmp_path, GOOD["grasps"], "list.json"))) == 3


def test_csv_sidecar_matches_json(tmp_path: Path) -> None:
    p = tmp_path / "out.csv"
    p.write_text("step,stamp,x,y,z,yaw,opening,success,destination,moved,reward\n"
                 "0,,0.01,-0.02,0.05,0.5,0.06,true,,auto,\n"
                 ",101.0,0.1,0.0,0.04,0.0,0.05,false,green_box,none,-0.5\n"
                 "3,101.5,0.0,0.0,0.03,1.0,0.04,1,,10 20; 11 21,\n")
    a = load_sidecar(p)
    b = load_sidecar(_json(tmp_path, GOOD))
    for x, y in zip(a, b, strict=True):
        assert (x.step, x.stamp, x.yaw, x.opening, x.success, x.destination, x.reward) == \
            (y.step, y.stamp, y.yaw, y.opening, y.success, y.destination, y.reward)
        np.testing.assert_array_equal(x.position, y.position)
        assert (x.moved is None) == (y.moved is None)
    np.testing.assert_array_equal(a[2].moved, b[2].moved)


@pytest.mark.parametrize("row, message", [
    ({"position": [0, 0, 0], "yaw": 0, "opening": 0.05, "success": True}, "'step' or 'stamp'"),
    ({"step": 0, "position": [0, 0], "yaw": 0, "opening": 0.05, "success": True}, "'position'"),
    ({"step": 0, "position": [0, 0, 0], "yaw": 0, "opening": -1, "success": True}, "'opening'"),
    ({"step": 0, "position": [0, 0, 0], "yaw": 0, "opening": 0.05}, "'success' is missing"),
    ({"step": 0, "position": [0, 0, 0], "yaw": 0, "opening": 0.05, "success": "maybe"}, "true or false"),
    ({"step": 1.5, "position": [0, 0, 0], "yaw": 0, "opening": 0.05, "success": True}, "whole number"),
    ({"step": 0, "position": [0, 0, 0], "yaw": "x", "opening": 0.05, "success": True}, "'yaw' must be a number"),
    ({"step": 0, "position": [0, 0, 0], "yaw": 0, "opening": 0.05, "success": True,
      "destination": "bin"}, "'destination' must be one of"),
    ({"step": 0, "position": [0, 0, 0], "yaw": 0, "opening": 0.05, "success": True,
      "moved": [[1, 2, 3]]}, "'moved' pixels"),
    ({"step": 0, "position": [0, 0, 0], "yaw": 0, "opening": 0.05, "success": True,
      "colour": "red"}, "unknown field"),
])
def test_bad_rows_name_the_row_and_the_field(tmp_path: Path, row: dict, message: str) -> None:
    with pytest.raises(InputError, match=rf"out.json row 1: .*{message}"):
        load_sidecar(_json(tmp_path, [row]))


def test_bad_files(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_sidecar(bad)
    with pytest.raises(InputError, match="version 2 is not supported"):
        load_sidecar(_json(tmp_path, {"version": 2, "grasps": []}))
    with pytest.raises(InputError, match=r"must be \.json or \.csv"):
        load_sidecar(_json(tmp_path, [], "out.yaml"))
    with pytest.raises(FileNotFoundError):
        load_sidecar(tmp_path / "none.json")


def test_rows_are_assigned_to_steps_by_step_or_stamp(tmp_path: Path) -> None:
    rows = load_sidecar(_json(tmp_path, GOOD))
    stamps = np.array([100.0, 100.5, 101.0, 101.5])
    got = assign_steps(rows, stamps, tolerance_s=0.02)
    assert sorted(got) == [0, 2, 3]
    with pytest.raises(InputError, match="row 2: no frame within 20 ms"):
        assign_steps(rows, stamps + 0.1, tolerance_s=0.02)
    late = load_sidecar(_json(tmp_path, [dict(GOOD["grasps"][0], step=3)], "late.json"))
    with pytest.raises(InputError, match="row 1: step 3 is beyond the 3 paired"):
        assign_steps(late, stamps[:3], tolerance_s=0.02)
    clash = [rows[0], rows[0]]
    with pytest.raises(InputError, match="step 0 already has a grasp"):
        assign_steps(clash, stamps, tolerance_s=0.02)
    disagree = load_sidecar(_json(tmp_path, [dict(GOOD["grasps"][2], step=1)], "d.json"))
    with pytest.raises(InputError, match="disagree"):
        assign_steps(disagree, stamps, tolerance_s=0.02)


def test_camera_pose_files(tmp_path: Path) -> None:
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    T[:3, 3] = [0.1, 0.2, 1.0]
    (tmp_path / "a.json").write_text(json.dumps({"T_world_camera": T.tolist()}))
    (tmp_path / "b.json").write_text(json.dumps({"translation": [0.1, 0.2, 1.0],
                                                  "rotation_xyzw": [1.0, 0.0, 0.0, 0.0]}))
    (tmp_path / "c.txt").write_text("# T_world_camera\n" + "\n".join(" ".join(map(str, r)) for r in T))
    for name in ("a.json", "b.json", "c.txt"):
        np.testing.assert_allclose(load_camera_pose(tmp_path / name), T, atol=1e-12)
    bad = T.copy()
    bad[0, 0] = 2.0
    (tmp_path / "bad.txt").write_text("\n".join(" ".join(map(str, r)) for r in bad))
    with pytest.raises(InputError, match="not a rigid transform"):
        load_camera_pose(tmp_path / "bad.txt")
    (tmp_path / "short.txt").write_text("1 0 0\n0 1 0\n")
    with pytest.raises(InputError, match="4x4"):
        load_camera_pose(tmp_path / "short.txt")


# ------------------------------------------------------------------ ground-truth scoring

def _belief(labels: list[list[int]], weights: list[float]) -> Belief:
    lab = np.asarray(labels, dtype=np.int32)
    w = np.asarray(weights, dtype=np.float64)
    same = np.einsum("c,cij->ij", w, (lab[:, :, None] == lab[:, None, :]).astype(float))
    return Belief(labels=lab, weights=w, hypotheses=[], composition_hypotheses=[],
                  hypothesis_prob=np.zeros(0), same_object=same)


def test_patch_truth_takes_the_majority_and_excludes_unlabelled_patches() -> None:
    patches = np.array([[0, 0, 1, 1, -1],
                        [0, 2, 1, 1, -1],
                        [2, 2, 3, 3, 3]])
    gt = np.array([[5, 5, 6, 6, 9],
                   [7, 0, 6, 5, 9],
                   [0, 0, 0, 0, 6]])
    truth = patch_truth(patches, gt, 4)
    np.testing.assert_array_equal(truth.object_of, [5, 6, -1, -1])
    np.testing.assert_allclose(truth.purity, [2 / 3, 3 / 4, 1.0, 2 / 3])
    with pytest.raises(InputError, match="differ"):
        patch_truth(patches, gt[:2], 4)


def test_canonical_labels_compare_partitions() -> None:
    np.testing.assert_array_equal(canonical([[7, 7, 3, 9], [0, 0, 1, 2]]),
                                  [[0, 0, 1, 2], [0, 0, 1, 2]])


def test_score_of_a_belief_against_known_truth() -> None:
    # patches 0,1 form one object, 2 another; patch 3 is unlabelled and ignored
    truth = PatchTruth(majority=np.array([4, 4, 2, -1]), share=np.ones(4))
    belief = _belief([[0, 1, 2, 3], [0, 0, 1, 1], [0, 0, 1, 2]], [0.5, 0.3, 0.2])
    s = score_belief(belief, truth)
    # compositions 2 and 3 both read {0,1},{2} on the evaluated patches
    assert s.true_mass == pytest.approx(0.5)
    assert not s.ml_correct and s.ml_weight == pytest.approx(0.5)
    # pairs (0,1): truth 1, marginal 0.5; (0,2): truth 0, marg 0; (1,2): truth 0, marg 0
    assert s.brier == pytest.approx(0.25 / 3)
    assert s.ml_brier == pytest.approx(1 / 3)  # the most likely composition splits (0,1)
    assert (s.n_evaluated, s.n_objects, s.n_pairs, s.n_compositions) == (3, 2, 3, 3)
    sure = score_belief(_belief([[0, 0, 1, 1]], [1.0]), truth)
    assert sure.true_mass == 1.0 and sure.ml_correct and sure.brier == 0.0 and sure.ml_brier == 0.0


def test_group_scores_and_reliability() -> None:
    from objcomp_replay.evaluation.labels import evaluated_pairs, reliability

    # groups {0,1,2} and {3,4}; truth: {0,1},{2} and {3,4}
    truth = PatchTruth(majority=np.array([4, 4, 2, 7, 7]), share=np.ones(5))
    groups = np.array([0, 0, 0, 1, 1])
    belief = _belief([[0, 0, 1, 2, 2], [0, 0, 1, 2, 3], [0, 1, 2, 3, 3]], [0.5, 0.3, 0.2])
    s = score_belief(belief, truth, groups=groups)
    assert s.true_mass == pytest.approx(0.5)
    assert s.n_groups == 2
    # group 0 right in compositions 1, 2 (0.8); group 1 right in 1, 3 (0.7)
    assert s.group_true_mass == pytest.approx(0.75)
    assert s.group_ml_correct == 1.0
    marg, ml, t = evaluated_pairs(belief, truth)
    assert marg.shape == ml.shape == t.shape == (10,)
    rows, ece = reliability(np.array([0.05, 0.05, 0.95, 0.95]), np.array([0, 0, 1, 0]), n_bins=10)
    assert [r["n"] for r in rows] == [2, 2]
    assert ece == pytest.approx(0.5 * 0.05 + 0.5 * 0.45)
