"""Reading RGB-D frames out of ROS 1 and rosbag2 recordings: encodings, pairing, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from objcomp_replay.bags import BagSource, FrameTopics, read_frames
from objcomp_replay.bags.frames import undistort
from objcomp_replay.bags.messages import (CameraModel, camera_model, image_to_depth_m,
                                          image_to_rgb, pose_to_matrix)
from objcomp_replay.bags.pairing import NO_MATCH, pair_nearest, pair_one_to_one
from objcomp_replay.bags.writer import BagLayout, write_rgbd_bag
from objcomp_replay.errors import BagError
from objcomp_replay.types import Frame

SHARED_TOPICS = FrameTopics(rgb="/camera/rgb/image_raw", depth="/camera/depth_registered/image_raw",
                            info="/camera/rgb/camera_info", labels="/ground_truth/instance_labels")
LAYOUT = BagLayout()
TOPICS = FrameTopics(rgb=LAYOUT.rgb, depth=LAYOUT.depth, info=LAYOUT.info, labels=LAYOUT.labels)
K = np.array([[80.0, 0.0, 31.5], [0.0, 80.0, 23.5], [0.0, 0.0, 1.0]])


def _frames(n: int = 3, seed: int = 0) -> tuple[list[Frame], list[np.ndarray]]:
    rng = np.random.default_rng(seed)
    frames, labels = [], []
    for i in range(n):
        depth = np.rint(rng.uniform(500, 2000, (48, 64))) / 1000.0
        depth[0, :5] = 0.0  # invalid pixels stay invalid
        T = np.eye(4)
        T[:3, 3] = [0.1 * i, 0.0, 1.0]
        frames.append(Frame(rgb=rng.integers(0, 256, (48, 64, 3), dtype=np.uint8),
                            depth=depth.astype(np.float32), K=K.copy(), T_world_camera=T,
                            stamp=100.0 + 0.5 * i))
        labels.append(rng.integers(0, 6, (48, 64)).astype(np.uint16))
    return frames, labels


def _bag(tmp_path: Path, kind: str, name: str, **layout: object) -> tuple[Path, list, list]:
    frames, labels = _frames()
    path = tmp_path / (f"{name}.bag" if kind == "ros1" else name)
    write_rgbd_bag(path, frames, kind=kind, layout=BagLayout(**layout), labels=labels,
                   with_pose=True)
    return path, frames, labels


# ------------------------------------------------------------------ the shared real bags

@pytest.mark.parametrize("name", ["osd_rgbd_2frames.bag", "osd_rgbd_2frames_ros2"])
def test_shared_bags_pair_both_frames_and_match_the_osd_pngs(shared_data: Path, name: str) -> None:
    from objcomp_replay.sources.osd import load_osd_frame

    frames = read_frames(shared_data / "rosbags" / name, SHARED_TOPICS)
    assert [f.index for f in frames] == [0, 1]
    assert [f.frame.stamp for f in frames] == [1700000000.0, 1700000001.0]
    for bf, osd_name in zip(frames, ["learn6", "test42"]):
        osd, label_obj = load_osd_frame(shared_data / "osd", osd_name)
        np.testing.assert_array_equal(bf.frame.K, osd.K)
        np.testing.assert_array_equal(bf.labels, label_obj)
        valid = osd.depth > 0  # the PNGs are cropped; the bags hold the original depth
        np.testing.assert_array_equal(bf.frame.depth[valid], osd.depth[valid])
        assert (bf.frame.depth > 0).sum() > valid.sum()
        # same scene in the same channel order (a channel swap would differ by ~100 on average)
        diff = np.abs(bf.frame.rgb.astype(int) - osd.rgb.astype(int))
        assert diff.mean() < 3.0
        assert bf.frame.T_world_camera is None
        np.testing.assert_array_equal(bf.frame.gt_body, np.where(label_obj > 0, label_obj, -1))


def test_ros1_and_ros2_shared_bags_give_identical_frames(shared_data: Path) -> None:
    a = read_frames(shared_data / "rosbags" / "osd_rgbd_2frames.bag", SHARED_TOPICS)
    b = read_frames(shared_data / "rosbags" / "osd_rgbd_2frames_ros2", SHARED_TOPICS)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.frame.rgb, y.frame.rgb)
        np.testing.assert_array_equal(x.frame.depth, y.frame.depth)
        np.testing.assert_array_equal(x.labels, y.labels)


def test_wrong_topic_lists_the_topics_and_types_of_the_bag(shared_data: Path) -> None:
    topics = FrameTopics(rgb="/camera/rgb/image", depth=SHARED_TOPICS.depth, info=SHARED_TOPICS.info)
    with pytest.raises(BagError) as err:
        read_frames(shared_data / "rosbags" / "osd_rgbd_2frames_ros2", topics)
    msg = str(err.value)
    assert "'/camera/rgb/image'" in msg
    assert "/camera/rgb/image_raw (sensor_msgs/msg/Image, 2 msgs)" in msg
    assert "/camera/rgb/camera_info (sensor_msgs/msg/CameraInfo, 2 msgs)" in msg


def test_topic_of_the_wrong_type_is_named(shared_data: Path) -> None:
    topics = FrameTopics(rgb=SHARED_TOPICS.rgb, depth=SHARED_TOPICS.depth, info=SHARED_TOPICS.rgb)
    with pytest.raises(BagError, match="has type sensor_msgs/msg/Image, expected "
                       "sensor_msgs/msg/CameraInfo"):
        with BagSource(shared_data / "rosbags" / "osd_rgbd_2frames.bag") as src:
            src.require(topics.info, ("sensor_msgs/msg/CameraInfo",), "info")


# ------------------------------------------------------------------ bags written here

@pytest.mark.parametrize("kind", ["ros1", "ros2-sqlite3", "ros2-mcap"])
@pytest.mark.parametrize("colour", ["rgb8", "bgr8", "png"])
def test_colour_encodings_decode_to_the_same_rgb(tmp_path: Path, kind: str, colour: str) -> None:
    path, frames, labels = _bag(tmp_path, kind, f"c_{colour}", colour_encoding=colour)
    got = read_frames(path, TOPICS)
    assert len(got) == len(frames)
    for bf, f, lab in zip(got, frames, labels):
        np.testing.assert_array_equal(bf.frame.rgb, f.rgb)
        np.testing.assert_array_equal(bf.frame.depth, f.depth)
        np.testing.assert_array_equal(bf.labels, lab)
        np.testing.assert_array_equal(bf.frame.K, K)


def test_jpeg_compressed_colour_is_close(tmp_path: Path) -> None:
    frames, _ = _frames(1)
    frames[0].rgb[:] = np.linspace(0, 255, 64, dtype=np.uint8)[None, :, None]  # smooth: jpeg-friendly
    path = write_rgbd_bag(tmp_path / "j.bag", frames, layout=BagLayout(colour_encoding="jpeg"))
    got = read_frames(path, FrameTopics(LAYOUT.rgb, LAYOUT.depth, LAYOUT.info))
    assert np.abs(got[0].frame.rgb.astype(int) - frames[0].rgb.astype(int)).mean() < 3.0


@pytest.mark.parametrize("kind", ["ros1", "ros2-mcap"])
def test_32fc1_depth_in_metres(tmp_path: Path, kind: str) -> None:
    path, frames, _ = _bag(tmp_path, kind, "d32", depth_encoding="32FC1")
    for bf, f in zip(read_frames(path, TOPICS), frames):
        assert bf.frame.depth.dtype == np.float32
        np.testing.assert_array_equal(bf.frame.depth, f.depth)
        assert np.all(bf.frame.depth[0, :5] == 0)


def test_pose_topic_gives_every_frame_its_pose(tmp_path: Path) -> None:
    path, frames, _ = _bag(tmp_path, "ros2-sqlite3", "pose")
    topics = FrameTopics(LAYOUT.rgb, LAYOUT.depth, LAYOUT.info, pose=LAYOUT.pose)
    for bf, f in zip(read_frames(path, topics), frames):
        np.testing.assert_allclose(bf.frame.T_world_camera, f.T_world_camera, atol=1e-12)


def test_small_stamp_skew_pairs_within_the_tolerance(tmp_path: Path) -> None:
    path, frames, _ = _bag(tmp_path, "ros1", "skew", depth_offset_s=0.012)
    got = read_frames(path, TOPICS, tolerance_s=0.02)
    assert len(got) == 3
    assert got[0].stamps["depth"] - got[0].stamps["rgb"] == 12_000_000


def test_depth_and_colour_that_never_pair_is_a_clear_error(tmp_path: Path) -> None:
    path, _, _ = _bag(tmp_path, "ros2-mcap", "apart", depth_offset_s=0.2)
    with pytest.raises(BagError, match=r"never pair within 20\.0 ms.*closest gap 200\.0 ms"):
        read_frames(path, TOPICS)
    assert len(read_frames(path, TOPICS, tolerance_s=0.25)) == 3


def test_wrong_topic_in_a_written_bag(tmp_path: Path) -> None:
    path, _, _ = _bag(tmp_path, "ros2-sqlite3", "wt")
    with pytest.raises(BagError, match=r"depth topic '/depth' is not in .*"
                       r"/camera/depth_registered/image_raw \(sensor_msgs/msg/Image, 3 msgs\)"):
        read_frames(path, FrameTopics(LAYOUT.rgb, "/depth", LAYOUT.info))


def test_unreadable_and_missing_bags(tmp_path: Path) -> None:
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 64)
    with pytest.raises(BagError, match="cannot read"):
        read_frames(junk, TOPICS)
    with pytest.raises(FileNotFoundError, match="bag not found"):
        read_frames(tmp_path / "missing.bag", TOPICS)


def test_max_frames_limits_the_frames(tmp_path: Path) -> None:
    path, _, _ = _bag(tmp_path, "ros1", "mf")
    assert [f.index for f in read_frames(path, TOPICS, max_frames=2)] == [0, 1]


# ------------------------------------------------------------------ message decoding

TS2 = get_typestore(Stores.ROS2_HUMBLE)


def _image_msg(arr: np.ndarray, encoding: str, *, pad: int = 0, big: bool = False) -> object:
    h, w = arr.shape[:2]
    rows = arr.reshape(h, -1)
    if big:
        rows = rows.astype(rows.dtype.newbyteorder(">"))
    raw = rows.view(np.uint8).reshape(h, -1)
    raw = np.concatenate([raw, np.zeros((h, pad), np.uint8)], axis=1)
    hdr = TS2.types["std_msgs/msg/Header"](
        stamp=TS2.types["builtin_interfaces/msg/Time"](sec=1, nanosec=5), frame_id="c")
    return TS2.types["sensor_msgs/msg/Image"](header=hdr, height=h, width=w, encoding=encoding,
                                              is_bigendian=int(big), step=raw.shape[1],
                                              data=raw.reshape(-1).copy())


def test_row_padding_and_big_endian_depth() -> None:
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 256, (5, 7, 3), dtype=np.uint8)
    np.testing.assert_array_equal(image_to_rgb(_image_msg(rgb, "rgb8", pad=3), "sensor_msgs/msg/Image"), rgb)
    bgra = np.concatenate([rgb[:, :, ::-1], np.full((5, 7, 1), 255, np.uint8)], axis=2)
    np.testing.assert_array_equal(image_to_rgb(_image_msg(bgra, "bgra8"), "sensor_msgs/msg/Image"), rgb)
    mm = rng.integers(0, 4000, (5, 7)).astype(np.uint16)
    got = image_to_depth_m(_image_msg(mm, "16UC1", pad=2, big=True), "sensor_msgs/msg/Image")
    np.testing.assert_array_equal(got, mm.astype(np.float32) / np.float32(1000.0))
    m = rng.uniform(0.5, 2.0, (5, 7)).astype(np.float32)
    m[1, 1] = np.nan
    got = image_to_depth_m(_image_msg(m, "32FC1", big=True), "sensor_msgs/msg/Image")
    assert got[1, 1] == 0.0
    np.testing.assert_array_equal(np.delete(got.ravel(), 8), np.delete(m.ravel(), 8))


def test_unsupported_encodings_and_short_data_are_bag_errors() -> None:
    with pytest.raises(BagError, match="colour encoding 'yuv422' is not supported"):
        image_to_rgb(_image_msg(np.zeros((2, 2, 2), np.uint8), "yuv422"), "sensor_msgs/msg/Image")
    with pytest.raises(BagError, match="depth encoding 'rgb8' is not supported"):
        image_to_depth_m(_image_msg(np.zeros((2, 2, 3), np.uint8), "rgb8"), "sensor_msgs/msg/Image")
    msg = _image_msg(np.zeros((4, 4, 3), np.uint8), "rgb8")
    msg.data = msg.data[:20]
    with pytest.raises(BagError, match="expected at least 12 bytes a row"):
        image_to_rgb(msg, "sensor_msgs/msg/Image")


def test_camera_info_without_calibration_is_rejected() -> None:
    info = TS2.types["sensor_msgs/msg/CameraInfo"]
    roi = TS2.types["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0,
                                                          do_rectify=False)
    hdr = TS2.types["std_msgs/msg/Header"](stamp=TS2.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                                           frame_id="c")
    msg = info(header=hdr, height=4, width=4, distortion_model="plumb_bob", d=np.zeros(5),
               k=np.zeros(9), r=np.eye(3).ravel(), p=np.zeros(12), binning_x=0, binning_y=0, roi=roi)
    with pytest.raises(BagError, match="no valid intrinsics"):
        camera_model(msg)


def test_pose_quaternion_must_be_unit() -> None:
    g = TS2.types
    hdr = g["std_msgs/msg/Header"](stamp=g["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="w")
    pose = g["geometry_msgs/msg/Pose"](position=g["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0),
                                       orientation=g["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=2.0))
    with pytest.raises(BagError, match="not unit length"):
        pose_to_matrix(g["geometry_msgs/msg/PoseStamped"](header=hdr, pose=pose),
                       "geometry_msgs/msg/PoseStamped")


def test_undistortion_moves_pixels_without_inventing_depths() -> None:
    rng = np.random.default_rng(5)
    depth = rng.choice(np.array([0.8, 1.5], np.float32), size=(48, 64))
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    cam = CameraModel(K=K, D=np.array([-0.3, 0.1, 0.0, 0.0, 0.0]), distortion_model="plumb_bob",
                      width=64, height=48)
    rgb_u, depth_u, lab_u = undistort(rgb, depth, depth.astype(np.int32), cam)
    assert not np.array_equal(depth_u, depth)
    assert set(np.unique(depth_u).tolist()) <= set(np.unique(depth).tolist()) | {0.0}  # nearest
    assert rgb_u.shape == rgb.shape and lab_u.dtype == np.int32
    with pytest.raises(BagError, match="distortion model 'equidistant'"):
        undistort(rgb, depth, None, CameraModel(K, cam.D, "equidistant", 64, 48))


# ------------------------------------------------------------------ pairing rules

def test_one_to_one_pairing_prefers_the_closest_pair() -> None:
    colour = np.array([0, 100, 200, 1000])
    depth = np.array([95, 205, 5000])
    # colour 0 and 100 both want depth 95; 100 is closer and wins; 0 has no second choice in range
    np.testing.assert_array_equal(pair_one_to_one(colour, depth, 10), [NO_MATCH, 0, 1, NO_MATCH])
    np.testing.assert_array_equal(pair_one_to_one(colour, depth, 100), [NO_MATCH, 0, 1, NO_MATCH])
    np.testing.assert_array_equal(pair_one_to_one(colour, np.array([], np.int64), 10), [-1] * 4)


def test_nearest_pairing_may_share_and_respects_the_tolerance() -> None:
    colour = np.array([0, 100, 200])
    info = np.array([90])
    np.testing.assert_array_equal(pair_nearest(colour, info, None), [0, 0, 0])
    np.testing.assert_array_equal(pair_nearest(colour, info, 15), [NO_MATCH, 0, NO_MATCH])


def _compressed_msg(fmt: str, payload: bytes) -> object:
    hdr = TS2.types["std_msgs/msg/Header"](
        stamp=TS2.types["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="c")
    return TS2.types["sensor_msgs/msg/CompressedImage"](
        header=hdr, format=fmt, data=np.frombuffer(payload, np.uint8).copy())


def test_compressed_depth_transport_16uc1_and_32fc1() -> None:
    """compressed_depth_image_transport: 12-byte config header, then a 16-bit PNG."""
    import struct

    import cv2

    rng = np.random.default_rng(9)
    mm = rng.integers(400, 3000, (6, 8)).astype(np.uint16)
    mm[0, 0] = 0
    ok, png = cv2.imencode(".png", mm)
    assert ok
    msg = _compressed_msg("16UC1; compressedDepth png", struct.pack("<iff", 0, 0.0, 0.0) + png.tobytes())
    np.testing.assert_array_equal(image_to_depth_m(msg, "sensor_msgs/msg/CompressedImage"),
                                  mm.astype(np.float32) / np.float32(1000.0))
    # 32FC1: inverse depth quantised as v = A / d + B (the transport's defaults: q = 100, max 10 m)
    q, dmax = 100.0, 10.0
    a = q * (q + 1.0)
    b = 1.0 - a / dmax
    depth = rng.uniform(0.5, 3.0, (6, 8))
    inv = np.rint(a / depth + b).astype(np.uint16)
    inv[0, 0] = 0  # invalid
    ok, png = cv2.imencode(".png", inv)
    msg = _compressed_msg("32FC1; compressedDepth png", struct.pack("<iff", 0, a, b) + png.tobytes())
    got = image_to_depth_m(msg, "sensor_msgs/msg/CompressedImage")
    assert got[0, 0] == 0.0
    mask = np.ones_like(got, bool)
    mask[0, 0] = False
    np.testing.assert_allclose(got[mask], depth[mask], rtol=0.002)  # quantisation error only
    bad = _compressed_msg("png", b"not an image")
    with pytest.raises(BagError, match="cannot be decoded"):
        image_to_depth_m(bad, "sensor_msgs/msg/CompressedImage")


def test_bare_rosbag2_files_open_without_their_folder(shared_data: Path, tmp_path: Path) -> None:
    bare = shared_data / "rosbags" / "osd_rgbd_2frames_ros2" / "osd_rgbd_2frames_ros2.mcap"
    frames = read_frames(bare, SHARED_TOPICS)
    assert len(frames) == 2
    path, originals, _ = _bag(tmp_path, "ros2-sqlite3", "sq")
    db3 = next(path.glob("*.db3"))
    got = read_frames(db3, TOPICS)
    np.testing.assert_array_equal(got[1].frame.rgb, originals[1].rgb)


def test_truncated_bags_are_bag_errors_with_a_repair_hint(shared_data: Path, tmp_path: Path) -> None:
    src = shared_data / "rosbags"
    cut1 = tmp_path / "cut.bag"
    cut1.write_bytes((src / "osd_rgbd_2frames.bag").read_bytes()[:1_500_000])
    with pytest.raises(BagError, match="rosbag reindex"):
        read_frames(cut1, SHARED_TOPICS)
    cut2 = tmp_path / "cut_ros2"
    cut2.mkdir()
    (cut2 / "metadata.yaml").write_bytes((src / "osd_rgbd_2frames_ros2" / "metadata.yaml").read_bytes())
    data = (src / "osd_rgbd_2frames_ros2" / "osd_rgbd_2frames_ros2.mcap").read_bytes()
    (cut2 / "osd_rgbd_2frames_ros2.mcap").write_bytes(data[: len(data) // 2])
    with pytest.raises(BagError, match="ros2 bag reindex"):
        read_frames(cut2, SHARED_TOPICS)
