"""Damaged bags (ROS 1, rosbag2 MCAP): import-bag imports every whole frame, then reports the
damage (exit 2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from objcomp_replay.bags import BagSource, read_frames
from objcomp_replay.cli import main
from objcomp_replay.errors import BagError
from objcomp_replay.replay.reader import EpisodeReader
from tests.test_bags_reader import SHARED_TOPICS

TOPICS = ["--rgb", SHARED_TOPICS.rgb, "--depth", SHARED_TOPICS.depth, "--info", SHARED_TOPICS.info]


@pytest.fixture()
def half_bag(shared_data: Path, tmp_path: Path) -> Path:
    data = (shared_data / "rosbags" / "osd_rgbd_2frames.bag").read_bytes()
    path = tmp_path / "half.bag"
    path.write_bytes(data[: len(data) // 2])  # the index and the second frame are gone
    return path


def test_cut_bag_is_read_chunk_by_chunk_and_says_so(half_bag: Path) -> None:
    with BagSource(half_bag) as source:
        assert source.damage and "cut off" in source.damage[0]
        counts = {t.name: t.count for t in source.topics().values()}
    assert counts[SHARED_TOPICS.rgb] == 1 and counts[SHARED_TOPICS.depth] == 1
    with pytest.raises(BagError, match="rosbag reindex"):  # the strict reader still refuses it
        read_frames(half_bag, SHARED_TOPICS)


def test_import_bag_imports_the_whole_frame_of_a_cut_bag(shared_data: Path, half_bag: Path,
                                                         tmp_path: Path, capsys) -> None:
    out = tmp_path / "half.mcap"
    assert main(["import-bag", str(half_bag), *TOPICS, "--out", str(out), "--samples", "200",
                 "--quiet"]) == 2
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("objcomp-replay import-bag: error:")
    assert "cut off" in err[0] and "imported its 1 whole frame(s)" in err[0]
    assert "imported 1 frame(s)" in cap.out
    (rec,) = list(EpisodeReader(out).steps())
    (whole,) = read_frames(shared_data / "rosbags" / "osd_rgbd_2frames.bag", SHARED_TOPICS,
                           max_frames=1)
    np.testing.assert_array_equal(rec.frame.rgb, whole.frame.rgb)
    np.testing.assert_array_equal(rec.frame.K, whole.frame.K)
    assert np.max(np.abs(rec.frame.depth - whole.frame.depth)) <= 0.0005  # stored as mm


def test_import_bag_imports_the_whole_frame_of_a_cut_rosbag2(shared_data: Path, tmp_path: Path,
                                                            capsys) -> None:
    src = shared_data / "rosbags" / "osd_rgbd_2frames_ros2"
    bag = tmp_path / "half_ros2"
    bag.mkdir()
    (bag / "metadata.yaml").write_bytes((src / "metadata.yaml").read_bytes())
    data = (src / "osd_rgbd_2frames_ros2.mcap").read_bytes()
    (bag / "osd_rgbd_2frames_ros2.mcap").write_bytes(data[: len(data) // 2])
    out = tmp_path / "half2.mcap"
    assert main(["import-bag", str(bag), *TOPICS, "--out", str(out), "--samples", "200",
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cut off" in err[0] and "imported its 1 whole frame(s)" in err[0]
    (rec,) = list(EpisodeReader(out).steps())
    (whole,) = read_frames(src, SHARED_TOPICS, max_frames=1)
    np.testing.assert_array_equal(rec.frame.rgb, whole.frame.rgb)


def test_a_corrupt_chunk_behind_an_intact_index_costs_only_its_frames(shared_data: Path,
                                                                      tmp_path: Path,
                                                                      capsys) -> None:
    """rosbags opens the bag from its index and fails on the chunk; the chunk reader takes over.

    The byte is the chunk's LZ4 frame magic: a ROS 1 bag has no checksum, so a flipped byte in a
    chunk's payload decompresses to wrong pixels that nothing can detect (README, Promises)."""
    data = bytearray((shared_data / "rosbags" / "osd_rgbd_2frames.bag").read_bytes())
    second = data.index(b"compression=lz4", 4200)  # the header of chunk 2 (frame 1's colour)
    data[data.index(b"\x04\x22\x4d\x18", second)] ^= 0xFF
    bag = tmp_path / "flipped.bag"
    bag.write_bytes(bytes(data))
    out = tmp_path / "flipped.mcap"
    assert main(["import-bag", str(bag), *TOPICS, "--out", str(out), "--samples", "200",
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "chunk 2 of the bag is corrupt" in err[0], err
    assert "imported its 1 whole frame(s)" in err[0]
    (rec,) = list(EpisodeReader(out).steps())
    (whole,) = read_frames(shared_data / "rosbags" / "osd_rgbd_2frames.bag", SHARED_TOPICS,
                           max_frames=1)
    np.testing.assert_array_equal(rec.frame.rgb, whole.frame.rgb)
