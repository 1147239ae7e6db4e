"""The scene and demo commands write panels; bad input is one line and exit 2."""

from __future__ import annotations

import cv2

from objcomp_replay.cli import main


def test_scene_command_writes_a_three_tile_panel(tmp_path, capsys):
    out = tmp_path / "scene.png"
    assert main(["scene", "--suite", "search-v1", "--index", "3", "--png", str(out),
                 "--width", "320", "--height", "240", "--noise"]) == 0
    img = cv2.imread(str(out))
    # three 320-px tiles plus the depth tile's colour scale
    assert img is not None and 3 * 320 < img.shape[1] < 4 * 320 and img.shape[0] > 240
    assert "search-v1[3]" in capsys.readouterr().out


def test_scene_command_rejects_unknown_suite_and_index(tmp_path, capsys):
    assert main(["scene", "--suite", "nope", "--index", "0", "--png", str(tmp_path / "a.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "search-v1" in err[0]
    assert main(["scene", "--suite", "search-v1", "--index", "999", "--png", str(tmp_path / "a.png")]) == 2
    assert "0..59" in capsys.readouterr().err
    assert main(["scene", "--suite", "search-v1", "--index", "0", "--png", str(tmp_path / "a.png"),
                 "--width", "300", "--height", "240"]) == 2


def test_demo_writes_one_panel_per_scene(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "demo"), "--scenes", "1", "--panels-only"]) == 0
    pngs = sorted(p.name for p in (tmp_path / "demo").glob("*.png"))
    assert pngs == ["clearing-v1-000.png", "clearing-v2-000.png", "search-v1-000.png",
                    "search-v2-000.png"]
    printed = capsys.readouterr().out
    assert all(name in printed for name in pngs)
    (tmp_path / "file").write_text("x")
    assert main(["demo", "--out", str(tmp_path / "file")]) == 2
