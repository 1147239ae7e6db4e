"""Frame sources: a PNG folder (``import-frames``), OSD frames and the bag sources feed the one
step loop; imported episodes read back, verify and get their table row."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from objcomp_replay.cli import main

FAST_MCMC = {"n_samples": 300, "n_ess": 50, "n_start": 10}  # verify re-runs whatever is recorded
FRAMES = ("learn20", "learn36")  # OSD learn split: stacked boxes, a cylinder behind boxes
K = (525.0, 525.0, 319.5, 239.5)


def write_folder(osd: Path, out: Path, names: tuple[str, ...] = FRAMES, *,
                 masks: bool = False, camera: str = "yaml") -> Path:
    """A PNG folder of real OSD learn frames in the import-frames layout."""
    for sub in ("rgb", "depth") + (("masks",) if masks else ()):
        (out / sub).mkdir(parents=True, exist_ok=True)
    for i, name in enumerate(names):
        stem = f"{i:06d}"
        shutil.copy(osd / f"{name}_rgb.png", out / "rgb" / f"{stem}.png")
        shutil.copy(osd / f"{name}_depth_mm.png", out / "depth" / f"{stem}.png")
        if masks:
            shutil.copy(osd / f"{name}_label_raw.png", out / "masks" / f"{stem}.png")
    fx, fy, cx, cy = K
    if camera == "yaml":
        (out / "camera.yaml").write_text(f"fx: {fx}\nfy: {fy}\ncx: {cx}\ncy: {cy}\n"
                                         "depth_scale: 0.001\nfps: 2.0\n")
    else:
        (out / "camera.json").write_text(json.dumps(
            {"K": [fx, 0, cx, 0, fy, cy, 0, 0, 1], "stamps": [10.0 + i for i in range(len(names))]}))
    return out


@pytest.fixture(scope="module")
def osd(shared_data: Path) -> Path:
    return shared_data / "osd-learn"


def _read(path: Path):
    from objcomp_replay.replay.reader import EpisodeReader

    reader = EpisodeReader(path)
    return reader, list(reader.steps())


def _verify(path: Path) -> None:
    from objcomp_replay.replay.verify import verify_episode

    result = verify_episode(path)
    assert result.read_error is None and result.steps
    assert all(not v.differences for v in result.steps), [v.differences for v in result.steps]


def test_png_folder_imports_reads_back_and_verifies(osd: Path, tmp_path: Path) -> None:
    from objcomp_replay.episodes_table import EPISODES_TABLE, read_table
    from objcomp_replay.replay.index import index_folder

    folder = write_folder(osd, tmp_path / "session")
    out = tmp_path / "runs" / "session.mcap"
    assert main(["import-frames", str(folder), "--out", str(out), "--samples", "300",
                 "--seed", "3", "--quiet"]) == 0
    reader, steps = _read(out)
    assert reader.config.suite == "frames:session" and reader.config.max_steps == 2
    assert [s.step for s in steps] == [0, 1]
    for rec, name in zip(steps, FRAMES, strict=True):
        bgr = cv2.imread(str(osd / f"{name}_rgb.png"), cv2.IMREAD_COLOR)
        mm = cv2.imread(str(osd / f"{name}_depth_mm.png"), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(rec.frame.rgb, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        np.testing.assert_array_equal(np.round(rec.frame.depth * 1000).astype(np.uint16), mm)
        np.testing.assert_allclose(rec.frame.K, [[525, 0, 319.5], [0, 525, 239.5], [0, 0, 1]])
        assert rec.frame.T_world_camera is None and rec.frame.masks is None
        assert rec.outcome is None and rec.sim_state is None and rec.percept.n_patches > 1
    assert [s.frame.stamp for s in steps] == [0.0, 0.5]  # index / fps
    assert reader.summary["source_folder"] == "session"
    assert reader.summary["stop_reason"] == "end of recording"
    _verify(out)
    written = read_table(out.parent / EPISODES_TABLE)
    assert written["episode"].tolist() == ["session"] and written["steps"].tolist() == [2]
    rebuilt = index_folder(out.parent).table
    assert written.equals(rebuilt)


def test_folder_outcomes_join_the_history(osd: Path, tmp_path: Path) -> None:
    from objcomp_replay.sources.folder import import_frames

    folder = write_folder(osd, tmp_path / "s", camera="json")
    plain = import_frames(folder, tmp_path / "plain.mcap", mcmc=FAST_MCMC, max_frames=1,
                          table=False)
    assert plain.n_frames == 1
    _, (step0,) = _read(tmp_path / "plain.mcap")
    g = step0.decision.grasp
    assert step0.frame.stamp == 10.0  # from the camera file's stamps
    (folder / "outcomes.json").write_text(json.dumps({"format": "objcomp-outcomes", "version": 1,
        "grasps": [{"stamp": 10.0, "position": g.position.tolist(), "yaw": g.yaw,
                    "opening": g.opening, "success": True}]}))
    out = tmp_path / "with.mcap"
    result = import_frames(folder, out, mcmc=FAST_MCMC, table=False)
    assert result.total_reward == 1.0  # a success moved off the table (the sidecar default)
    reader, steps = _read(out)
    assert steps[0].outcome.success and steps[1].outcome is None
    assert [len(s.history) for s in steps] == [0, 1]
    assert reader.summary["outcomes_file"] == "outcomes.json"
    np.testing.assert_allclose(steps[1].history[0].grasp.position, g.position)
    _verify(out)


def test_masks_folder_import_records_the_masks_and_verifies(osd: Path, tmp_path: Path) -> None:
    folder = write_folder(osd, tmp_path / "m", names=("learn36",), masks=True)
    out = tmp_path / "masks.mcap"
    assert main(["import-frames", str(folder), "--masks", str(folder / "masks"), "--out",
                 str(out), "--samples", "300", "--quiet", "--no-table"]) == 0
    _, (rec,) = _read(out)
    parts = cv2.imread(str(osd / "learn36_label_raw.png"), cv2.IMREAD_UNCHANGED).astype(np.int32)
    np.testing.assert_array_equal(rec.frame.masks, parts)
    labels = rec.percept.patch_labels
    for i in range(rec.percept.n_patches):  # every patch inside one part of the masks
        assert len(np.unique(parts[labels == i])) == 1
    _verify(out)  # perception re-runs on the recorded masks


def test_osd_frames_are_a_source(osd: Path, tmp_path: Path) -> None:
    from objcomp_replay.sources.importer import import_episode, real_config
    from objcomp_replay.sources.osd import OsdFrames
    from objcomp_replay.sources.outcomes import NoOutcomes

    frames = OsdFrames(osd, ["learn20"])
    h, w = frames.shape
    config = real_config("osd:learn20", task="clearing", method="best-segmentation", seed=1,
                         n_frames=frames.n_frames, width=w, height=h, mcmc=FAST_MCMC)
    out = tmp_path / "osd.mcap"
    import_episode(frames, NoOutcomes(), config, out, n_frames=1, source={"source": "osd"},
                   table=False)
    _, (rec,) = _read(out)
    assert rec.frame.gt_body is not None and int(rec.frame.gt_body.max()) >= 2
    _verify(out)


def test_folder_errors_are_one_line(osd: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    folder = write_folder(osd, tmp_path / "bad", names=("learn20",))
    (folder / "camera.yaml").write_text("fx: [1, 2\n")
    assert main(["import-frames", str(folder), "--out", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "camera.yaml" in err and "Traceback" not in err
    (folder / "camera.yaml").write_text("fx: 525\nfy: 525\n")
    assert main(["import-frames", str(folder), "--out", str(tmp_path / "x.mcap")]) == 2
    assert "fx, fy, cx, cy" in capsys.readouterr().err
    (folder / "camera.yaml").unlink()
    assert main(["import-frames", str(folder), "--out", str(tmp_path / "x.mcap")]) == 2
    assert "no camera file" in capsys.readouterr().err
    assert main(["import-frames", str(tmp_path / "nowhere"), "--out",
                 str(tmp_path / "x.mcap")]) == 2
    assert not (tmp_path / "x.mcap").exists()


def test_unpaired_colour_is_dropped_and_masks_must_match(osd: Path, tmp_path: Path) -> None:
    from objcomp_replay.errors import InputError
    from objcomp_replay.sources.folder import FolderFrames

    folder = write_folder(osd, tmp_path / "d", masks=True)
    (folder / "depth" / "000001.png").unlink()
    frames = FolderFrames.open(folder)
    assert frames.stems == ["000000"] and frames.dropped == {"no depth image of the same name": 1}
    (folder / "masks" / "000000.png").unlink()
    with pytest.raises(InputError, match="no mask for frame 000000"):
        FolderFrames.open(folder, masks=folder / "masks")


def test_bag_sources_and_info_lists_topics(shared_data: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    from objcomp_replay.bags import BagSource, FrameTopics
    from objcomp_replay.bags.frames import plan_frames
    from objcomp_replay.sources.rosbag import Ros1BagFrames, Rosbag2Frames, bag_frames

    topics = FrameTopics(rgb="/camera/rgb/image_raw", depth="/camera/depth_registered/image_raw",
                         info="/camera/rgb/camera_info")
    for name, cls in (("osd_rgbd_2frames.bag", Ros1BagFrames),
                      ("osd_rgbd_2frames_ros2", Rosbag2Frames)):
        with BagSource(shared_data / "rosbags" / name) as source:
            frames = bag_frames(source, plan_frames(source, topics))
            assert type(frames) is cls and frames.shape == (480, 640)
            got = [frames.next_frame(), frames.next_frame(), frames.next_frame()]
            assert got[0] is not None and got[1] is not None and got[2] is None
            assert got[0].stamp < got[1].stamp
        assert main(["info", str(shared_data / "rosbags" / name)]) == 0
        out = capsys.readouterr().out
        assert "/camera/depth_registered/image_raw" in out and "sensor_msgs/msg/Image" in out
        assert "/ground_truth/instance_labels" in out


def test_import_bag_takes_a_masks_folder(shared_data: Path, tmp_path: Path) -> None:
    """The bag's first frame is OSD learn6: its raw part labels are that frame's masks."""
    masks = tmp_path / "masks"
    masks.mkdir()
    shutil.copy(shared_data / "osd-learn" / "learn6_label_raw.png", masks / "000000.png")
    out = tmp_path / "bag_masks.mcap"
    assert main(["import-bag", str(shared_data / "rosbags" / "osd_rgbd_2frames.bag"),
                 "--rgb", "/camera/rgb/image_raw", "--depth", "/camera/depth_registered/image_raw",
                 "--info", "/camera/rgb/camera_info", "--masks", str(masks), "--max-frames", "1",
                 "--samples", "300", "--out", str(out), "--quiet", "--no-table"]) == 0
    reader, (rec,) = _read(out)
    parts = cv2.imread(str(masks / "000000.png"), cv2.IMREAD_UNCHANGED).astype(np.int32)
    np.testing.assert_array_equal(rec.frame.masks, parts)
    assert rec.percept.n_patches >= 2 and reader.summary["masks_folder"] == "masks"
    for i in range(rec.percept.n_patches):
        assert len(np.unique(parts[rec.percept.patch_labels == i])) == 1
    _verify(out)
    # too few masks for the frames: one line, nothing written
    assert main(["import-bag", str(shared_data / "rosbags" / "osd_rgbd_2frames.bag"),
                 "--rgb", "/camera/rgb/image_raw", "--depth", "/camera/depth_registered/image_raw",
                 "--info", "/camera/rgb/camera_info", "--masks", str(masks),
                 "--out", str(tmp_path / "no.mcap")]) == 2
    assert not (tmp_path / "no.mcap").exists()


def test_info_of_a_cut_bag_lists_what_is_left_then_fails(shared_data: Path, tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    data = (shared_data / "rosbags" / "osd_rgbd_2frames.bag").read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) * 6 // 10])
    assert main(["info", str(cut)]) == 2
    cap = capsys.readouterr()
    assert "/camera/rgb/image_raw" in cap.out and "1 messages" in cap.out
    assert len(cap.err.strip().splitlines()) == 1 and "cut off" in cap.err
    # a bare MCAP that is not an episode stays an error of info (not taken for a bag silently)
    assert main(["info", str(tmp_path)]) == 2
