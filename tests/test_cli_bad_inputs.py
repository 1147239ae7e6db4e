"""The last bad inputs a new user hit (issue 26, item 5): one line naming the option or the damage,
exit 2, and no work done first where the input can be checked first.

Style of tests/test_cli_fuzz.py: ``cli.main`` in-process, exactly one stderr line
``objcomp-replay CMD: error: ...``, no traceback. "No work first" is checked by what the command
would have printed or written had it started (a progress line, a report, an output file).
"""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap_damage import mcap_records

from objcomp_replay.cli import main

UNWRITABLE = Path("/proc/objcomp-no-such-folder")  # no one, root included, may make a folder here


def _one_line(capsys, code: int) -> tuple[str, str]:
    """(the error line, stdout); asserts exit 2, one stderr line of the CLI's form, no traceback."""
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err + cap.out
    assert code == 2, (code, cap.err)
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert re.match(r"objcomp-replay [a-z-]+: error: ", lines[0]), lines[0]
    return lines[0], cap.out


@pytest.fixture(scope="module")
def damaged(search_episode: Path, tmp_path_factory) -> dict[str, Path]:
    """The 3-step recording with step 1's chunk corrupt (one byte flipped), and cut after step 0."""
    root = tmp_path_factory.mktemp("bad_inputs")
    data = search_episode.read_bytes()
    chunks = sorted((pos, n) for op, pos, n in mcap_records(data) if op == 0x06)
    assert len(chunks) >= 4  # config, steps 0, 1, 2
    flipped = bytearray(data)
    pos, n = chunks[2]  # the chunk of step 1
    flipped[pos + 9 + n // 2] ^= 0xFF
    out = {"good": search_episode, "corrupt": root / "corrupt.mcap", "cut": root / "cut.mcap",
           "root": root}
    out["corrupt"].write_bytes(bytes(flipped))
    out["cut"].write_bytes(data[:chunks[2][0] + 9 + chunks[2][1] // 2])  # cut inside step 1
    return out


# ------------------------------------------------------------------ damaged recordings


def test_diff_of_a_good_and_a_corrupt_recording_names_the_corruption(damaged, capsys):
    line, out = _one_line(capsys, main(["diff", str(damaged["good"]), str(damaged["corrupt"])]))
    assert "corrupt" in line and "cut off" not in line and "corrupt.mcap" in line
    assert "step 1" in line
    assert "cut off" not in out  # the note says what the reader found, too
    # the readable steps were still compared and printed before the error
    assert re.search(r"^ +0 ", out, re.M) and re.search(r"^ +2 ", out, re.M), out


def test_diff_of_a_good_and_a_cut_recording_says_cut_off(damaged, capsys):
    line, _ = _one_line(capsys, main(["diff", str(damaged["good"]), str(damaged["cut"])]))
    assert "cut off" in line and "cut.mcap" in line


@pytest.mark.parametrize("which,damage", [("corrupt", "corrupt"), ("cut", "cut off")])
def test_branch_at_a_lost_step_names_the_damage(damaged, capsys, which, damage):
    code = main(["branch", str(damaged[which]), "--at", "1", "--method", "max-utility",
                 "--out", str(damaged["root"] / f"branch_{which}")])
    line, _ = _one_line(capsys, code)
    assert damage in line and "no step 1 in the recording" not in line, line
    assert "step 1" in line


# ------------------------------------------------------------------ perceive


@pytest.fixture(scope="module")
def images(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("perceive_inputs")
    paths = {"rgb": root / "rgb.png", "depth16": root / "depth16.png",
             "depth8": root / "depth8.png", "root": root}
    cv2.imwrite(str(paths["rgb"]), np.full((48, 64, 3), 120, np.uint8))
    cv2.imwrite(str(paths["depth16"]), np.full((48, 64), 900, np.uint16))
    cv2.imwrite(str(paths["depth8"]), np.full((48, 64), 200, np.uint8))
    return paths


def _perceive(images, depth: str, *extra: str, cx: str = "32", cy: str = "24") -> list[str]:
    return ["perceive", "--rgb", str(images["rgb"]), "--depth", str(images[depth]), "--fx", "60",
            "--fy", "60", "--cx", cx, "--cy", cy, "--png", str(images["root"] / "out.png"),
            *extra]


def test_perceive_refuses_an_8_bit_depth_png(images, capsys):
    line, out = _one_line(capsys, main(_perceive(images, "depth8")))
    assert "--depth" in line and "8-bit" in line and "16-bit" in line
    assert not (images["root"] / "out.png").exists() and out == ""


@pytest.mark.parametrize("cx,cy,named", [("640", "24", "--cx"), ("32", "-1", "--cy"),
                                         ("319.5", "239.5", "--cx")])
def test_perceive_refuses_intrinsics_of_another_image_size(images, capsys, cx, cy, named):
    line, out = _one_line(capsys, main(_perceive(images, "depth16", cx=cx, cy=cy)))
    assert named in line and "64x48" in line
    assert not (images["root"] / "out.png").exists() and out == ""


@pytest.mark.parametrize("given", [["--rgb", "RGB"], ["--depth", "DEPTH"],
                                   ["--rgb", "RGB", "--depth", "DEPTH", "--fx", "60"]])
def test_perceive_suite_with_image_files_is_refused_not_ignored(images, capsys, given):
    argv = ["perceive", "--suite", "search-v1", "--png", str(images["root"] / "suite.png")]
    files = {"RGB": str(images["rgb"]), "DEPTH": str(images["depth16"])}
    code = main(argv + [files.get(g, g) for g in given])
    line, out = _one_line(capsys, code)
    assert "--suite" in line and given[0] in line
    assert not (images["root"] / "suite.png").exists() and out == ""


# ------------------------------------------------------------------ output paths, checked first


@pytest.mark.parametrize("argv,option", [
    (lambda d: ["counterfactual", str(d["good"]), "--methods", "all", "--out",
                str(UNWRITABLE / "t.parquet")], "--out"),
    (lambda d: ["compare", str(d["good"].parent), "--plot", str(UNWRITABLE / "f.png")], "--plot"),
    (lambda d: ["train-pair-model", "--out", str(UNWRITABLE / "m.json")], "--out"),
    (lambda d: ["scene", "--suite", "search-v1", "--index", "0", "--png",
                str(UNWRITABLE / "s.png")], "--png"),
    (lambda d: ["simulate", "--task", "search", "--method", "pomdp", "--out",
                str(UNWRITABLE / "sim")], "--out"),
], ids=["counterfactual --out", "compare --plot", "train-pair-model --out", "scene --png",
        "simulate --out"])
def test_an_unwritable_output_path_is_refused_before_the_work(damaged, capsys, argv, option):
    line, out = _one_line(capsys, main(argv(damaged)))
    assert f"argument {option}: cannot write {UNWRITABLE}" in line, line
    assert out == ""  # no step decided, no report, no scene built


def test_an_output_folder_without_write_permission_is_refused(damaged, capsys, tmp_path,
                                                               monkeypatch):
    """Where permission bits do decide (not root), they are read too."""
    import os

    locked = tmp_path / "locked"
    locked.mkdir()
    monkeypatch.setattr(os, "access", lambda path, mode: Path(path) != locked)
    line, out = _one_line(capsys, main(["simulate", "--task", "search", "--method", "pomdp",
                                        "--out", str(locked)]))
    assert "argument --out: cannot write in" in line and out == ""


# ------------------------------------------------------------------ import-bag


def test_import_bag_of_random_bytes_says_it_is_not_a_bag(tmp_path, capsys):
    bag = tmp_path / "random.bag"
    bag.write_bytes(np.random.default_rng(0).bytes(4096))
    line, _ = _one_line(capsys, main(["import-bag", str(bag), "--rgb", "a", "--depth", "b",
                                      "--info", "c", "--out", str(tmp_path / "o.mcap")]))
    assert "is not a ROS bag" in line
    assert "UnicodeDecodeError" not in line and "reindex" not in line
    assert not (tmp_path / "o.mcap").exists()


def test_import_bag_of_an_empty_folder_says_so(tmp_path, capsys):
    bag = tmp_path / "session"
    bag.mkdir()
    line, _ = _one_line(capsys, main(["import-bag", str(bag), "--rgb", "a", "--depth", "b",
                                      "--info", "c", "--out", str(tmp_path / "o.mcap")]))
    assert "is an empty folder, not a rosbag2 recording" in line
    assert "FileNotFoundError" not in line and "Expected metadata file" not in line


# ------------------------------------------------------------------ train-pair-model


def test_train_pair_model_with_too_few_real_frames_says_how_many_are_needed(tmp_path, capsys):
    frames = tmp_path / "learn"
    frames.mkdir()
    for i in range(4):  # four labelled learn frames (their content is never read)
        for part in ("rgb", "depth_mm", "label_obj"):
            cv2.imwrite(str(frames / f"learn{i}_{part}.png"), np.zeros((8, 8), np.uint8))
    line, out = _one_line(capsys, main(["train-pair-model", "--suites", "", "--real-frames",
                                        str(frames), "--out", str(tmp_path / "m.json")]))
    assert "--real-frames" in line and "holds 4 labelled frame(s)" in line
    assert "at least 5" in line and not (tmp_path / "m.json").exists()
