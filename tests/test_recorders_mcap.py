"""The MCAP recorder: exact round trip, determinism, and the three outside readers opening the file."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from objcomp_replay.types import Workspace
from recording_fixtures import assert_same, make_config, make_empty_step, make_step

from objcomp_replay.errors import InputError
from objcomp_replay.replay import EpisodeReader
from objcomp_replay.depth_codec import depth_to_mm
from recorders import McapEpisodeWriter
from recorders.codecs.frame import frame_messages
from recorders.codecs.percept import _PERCEPT_FIELDS
from recorders.topics import (TOPIC_BELIEF, TOPIC_CONFIG, TOPIC_CONNECTIONS, TOPIC_DECISION,
                              TOPIC_DEPTH, TOPIC_DEPTH_EXACT, TOPIC_INFO, TOPIC_OUTCOME,
                              TOPIC_PATCHES, TOPIC_RGB, TOPIC_STEP_END, TOPIC_SUMMARY, TOPIC_TYPES)

N_STEPS = 3


def _steps() -> list:
    steps = [make_step(s, seed=11) for s in range(N_STEPS)]
    steps[-1] = make_step(N_STEPS - 1, seed=11, with_outcome=False)  # a recorded-session step
    return steps


def _write(path: Path, steps: list, summary: dict | None = None) -> McapEpisodeWriter:
    with McapEpisodeWriter(path, make_config(seed=11)) as w:
        for s in steps:
            w.write_step(s)
        w.write_summary(summary or {"total_reward": 1.5, "n_grasps": 2, "timings": {"belief": 2.0}})
    return w


@pytest.fixture(scope="module")
def episode(tmp_path_factory) -> tuple[Path, list]:
    steps = _steps()
    path = tmp_path_factory.mktemp("mcap") / "episode.mcap"
    _write(path, steps)
    return path, steps


def test_round_trip_is_exact(episode):
    path, steps = episode
    reader = EpisodeReader(path)
    assert_same(make_config(seed=11), reader.config, "config")
    back = list(reader.steps())
    assert len(back) == N_STEPS
    for orig, got in zip(steps, back):
        assert_same(orig, got, f"step{orig.step}")
    assert back[-1].outcome is None and back[0].outcome is not None
    assert reader.summary == {"total_reward": 1.5, "n_grasps": 2, "timings": {"belief": 2.0}}
    assert not reader.truncated and reader.cut_reason == ""


def test_same_episode_gives_the_same_bytes(episode, tmp_path):
    path, steps = episode
    again = tmp_path / "again.mcap"
    _write(again, steps)
    assert again.read_bytes() == path.read_bytes()


def test_hallucination_belief_and_extra_fields_round_trip(tmp_path):
    step = make_step(1, seed=3, method="pomdp-hallucination")
    assert step.belief.hidden_prob is not None
    extra = {f.name for f in dataclasses.fields(type(step.percept))} - _PERCEPT_FIELDS
    # a field added to Percept after schema v1 travels in extra_json
    assert "workspace" in extra
    step.percept.workspace = Workspace(x_min=-0.25)
    path = tmp_path / "h.mcap"
    _write(path, [step])
    (got,) = list(EpisodeReader(path).steps())
    assert_same(step, got)


def test_depth_is_16uc1_millimetres_and_off_grid_depth_stays_exact(tmp_path):
    step = make_step(0, seed=5)
    on_grid = [t for t, _ in frame_messages(step.frame)]
    assert TOPIC_DEPTH_EXACT not in on_grid  # quantised depth needs no exact copy
    step.frame.depth = step.frame.depth + np.float32(1e-4)  # not whole millimetres any more
    path = tmp_path / "d.mcap"
    _write(path, [step])
    (got,) = list(EpisodeReader(path).steps())
    assert_same(step.frame.depth, got.frame.depth)
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        msgs = {c.topic: m for _, c, _, m in r.iter_decoded_messages()}
    depth = msgs[TOPIC_DEPTH]
    assert depth.encoding == "16UC1"
    mm = np.frombuffer(depth.data, "<u2").reshape(depth.height, depth.width)
    np.testing.assert_array_equal(mm, depth_to_mm(step.frame.depth))


def test_mcap_reader_with_crc_validation(episode):
    path, _ = episode
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()], validate_crcs=True)
        summary = r.get_summary()
        topics = [c.topic for _, c, _, _ in r.iter_decoded_messages(log_time_order=False)]
    assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
    assert len(summary.chunk_indexes) >= N_STEPS + 1  # at least one chunk per step + the config
    assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
    assert topics[0] == TOPIC_CONFIG and topics[-1] == TOPIC_SUMMARY
    assert topics.count(TOPIC_STEP_END) == N_STEPS


def test_rosbags_anyreader_decodes_every_message(episode):
    from rosbags.highlevel import AnyReader

    path, steps = episode
    seen: dict[str, int] = {}
    with AnyReader([path]) as reader:
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
            if conn.topic == TOPIC_RGB and seen[conn.topic] == 1:
                assert msg.encoding == "rgb8"
                rgb = np.asarray(msg.data, np.uint8).reshape(msg.height, msg.width, 3)
                np.testing.assert_array_equal(rgb, steps[0].frame.rgb)
            if conn.topic == TOPIC_CONNECTIONS and seen[conn.topic] == 1:
                np.testing.assert_array_equal(np.asarray(msg.pair_prob).reshape(30, 30),
                                              steps[0].percept.pair_prob)
    assert seen[TOPIC_DECISION] == N_STEPS and seen[TOPIC_CONFIG] == 1
    assert TOPIC_OUTCOME in seen and seen[TOPIC_OUTCOME] == N_STEPS - 1


def test_rerun_mcap_importer_converts_the_file(episode, tmp_path, rerun_mcap_convert):
    from rerun.chunk import RrdReader

    path, _ = episode
    out = tmp_path / "from_mcap.rrd"
    proc = rerun_mcap_convert(path, out)
    assert proc.returncode == 0, proc.stderr
    assert "error" not in proc.stderr.lower()
    columns: dict[str, set] = {}
    for chunk in RrdReader(out).stream():
        columns.setdefault(chunk.entity_path, set()).update(chunk.to_record_batch().schema.names)
    # sensor_msgs decoded semantically; the project's own messages through ROS 2 reflection
    assert "Image:buffer" in columns[TOPIC_RGB]
    assert "DepthImage:buffer" in columns[TOPIC_DEPTH]
    assert "Pinhole:image_from_camera" in columns[TOPIC_INFO]
    for topic in (TOPIC_DECISION, TOPIC_BELIEF, TOPIC_PATCHES):
        name = TOPIC_TYPES[topic].replace("/", ".")
        assert f"{name}:message" in columns[topic], columns[topic]


def test_bad_record_writes_nothing_and_closed_writer_refuses(tmp_path):
    path = tmp_path / "bad.mcap"
    good = make_step(0, seed=2, height=48, width=64, n_patches=6, n_compositions=8)
    bad = make_step(1, seed=2, height=48, width=64, n_patches=6, n_compositions=8)
    bad.frame.rgb = bad.frame.rgb.astype(np.float32)
    w = McapEpisodeWriter(path, make_config())
    w.write_step(good)
    with pytest.raises(InputError, match="uint8"):
        w.write_step(bad)
    odd = make_step(1, seed=2, height=48, width=64, n_patches=6, n_compositions=8)
    odd.belief.stats["sampler"] = object()  # nothing can record this exactly
    with pytest.raises(InputError, match=r"belief.stats\['sampler'\]"):
        w.write_step(odd)
    w.close()
    with pytest.raises(InputError, match="closed"):
        w.write_step(good)
    reader = EpisodeReader(path)
    # closed without write_summary: the file says the episode did not reach its end
    assert reader.n_steps == 1 and reader.truncated and reader.interrupted
    assert reader.summary["interrupted"] == "closed before its end"
    assert "interrupted" in reader.cut_reason


def test_empty_table_and_real_frame_without_pose_round_trip(tmp_path):
    """A cleared table (no patches, no compositions) seen by a real camera (no pose, no truth)."""
    step = make_empty_step()
    path = tmp_path / "empty.mcap"
    _write(path, [step])
    (got,) = list(EpisodeReader(path).steps())
    assert_same(step, got)
    assert got.frame.T_world_camera is None and got.frame.gt_body is None
