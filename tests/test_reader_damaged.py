"""The episode reader on damaged and foreign files, and the ``info`` command's exit codes."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.writer import Writer as Ros2Writer
from mcap_damage import MCAP_RECORD_KINDS, mcap_records
from recording_fixtures import assert_same, make_config, make_step

from objcomp_replay.cli import main
from objcomp_replay.errors import RecordingError, SchemaVersionError, TruncatedRecordingError
from objcomp_replay.replay import EpisodeReader
from recorders import McapEpisodeWriter
from recorders.codecs.config import config_msg
from recorders.codecs.frame import frame_messages
from recorders.topics import TOPIC_CONFIG, TOPIC_DECISION, TOPIC_TYPES
from recorders.msgs import msgdef

SMALL = dict(height=120, width=160, n_patches=12, n_compositions=20, n_candidates=6)
TESTS = Path(__file__).resolve().parent


def _small_steps(n: int, seed: int = 4) -> list:
    return [make_step(s, seed=seed, **SMALL) for s in range(n)]


@pytest.fixture(scope="module")
def small_episode(tmp_path_factory) -> tuple[Path, list]:
    steps = _small_steps(4)
    path = tmp_path_factory.mktemp("damaged") / "small.mcap"
    with McapEpisodeWriter(path, make_config(seed=4)) as w:
        for s in steps:
            w.write_step(s)
        w.write_summary({"total_reward": 0.0})
    return path, steps


def test_missing_file_names_the_path_and_a_directory_is_refused(tmp_path):
    missing = tmp_path / "nope.mcap"
    with pytest.raises(FileNotFoundError, match="nope.mcap"):
        EpisodeReader(missing)
    with pytest.raises(RecordingError, match="directory"):
        EpisodeReader(tmp_path)


@pytest.mark.parametrize("content", [b"", b"hello, not an mcap\n", b"\x89MCAP0\r\n"])
def test_not_an_mcap_is_a_recording_error(tmp_path, content):
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    with pytest.raises(RecordingError):
        EpisodeReader(path)


def test_mcap_that_is_not_an_episode(tmp_path):
    path = tmp_path / "images.mcap"
    step = make_step(0, **SMALL)
    with Ros2Writer(str(path)) as w:
        schema = w.register_msgdef("sensor_msgs/msg/Image", msgdef("sensor_msgs/msg/Image"))
        topic, msg = frame_messages(step.frame)[0]
        w.write_message(topic, schema, msg, log_time=1)
    with pytest.raises(RecordingError, match="not an objcomp episode"):
        EpisodeReader(path)


def test_unknown_schema_version(tmp_path):
    path = tmp_path / "future.mcap"
    with Ros2Writer(str(path)) as w:
        name = TOPIC_TYPES[TOPIC_CONFIG]
        schema = w.register_msgdef(name, msgdef(name))
        msg = config_msg(make_config())
        msg["schema_version"] = 99
        w.write_message(TOPIC_CONFIG, schema, msg, log_time=0)
    with pytest.raises(SchemaVersionError, match="99"):
        EpisodeReader(path)


def _step_end_offsets(path: Path) -> list[int]:
    """File offset just past the chunk holding each step's end marker (chunk per step)."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    return sorted(ci.chunk_start_offset + ci.chunk_length for ci in summary.chunk_indexes)


def test_truncated_file_yields_every_complete_step(small_episode, tmp_path):
    path, steps = small_episode
    data = path.read_bytes()
    ends = _step_end_offsets(path)  # [config chunk, step 0, step 1, ...]
    for n_complete, cut in [(0, ends[1] - 10), (1, ends[1] + 40), (2, ends[3] - 200),
                            (3, ends[4] - 1), (4, len(data) - 30)]:
        cut_path = tmp_path / f"cut{cut}.mcap"
        cut_path.write_bytes(data[:cut])
        reader = EpisodeReader(cut_path)
        assert reader.truncated, cut
        assert reader.n_steps == n_complete, (cut, reader.cut_reason)
        assert "cut off" in reader.cut_reason
        got = list(reader.steps())
        assert len(got) == n_complete
        for orig, back in zip(steps, got):
            assert_same(orig, back)
        with pytest.raises(TruncatedRecordingError) as err:
            reader.raise_if_truncated()
        assert err.value.complete_steps == n_complete


@pytest.mark.parametrize("lost", [0, 1, 3])
def test_corrupt_chunk_is_skipped_and_every_other_step_survives(small_episode, tmp_path, lost):
    """A CRC failure in one step's chunk costs that step only, named in the reason."""
    path, steps = small_episode
    with open(path, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    target = chunks[1 + lost]  # chunk 0 holds the config
    data = bytearray(path.read_bytes())
    middle = target.chunk_start_offset + target.chunk_length // 2
    data[middle] ^= 0xFF
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(data))
    reader = EpisodeReader(bad)
    assert reader.truncated
    assert f"step {lost} lost: the chunk at byte {target.chunk_start_offset} is corrupt" in \
        reader.cut_reason
    assert "cut off" not in reader.cut_reason
    kept = [s for s in steps if s.step != lost]
    assert reader.n_steps == len(kept)
    got = list(reader.steps())
    assert [g.step for g in got] == [k.step for k in kept]
    for orig, back in zip(kept, got):
        assert_same(orig, back)
    assert [s.step for s in reader.step_summaries()] == [k.step for k in kept]


_CHILD = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from recording_fixtures import make_config, make_step
    from recorders import McapEpisodeWriter
    w = McapEpisodeWriter({path!r}, make_config(seed=9))
    for s in range(1000):
        w.write_step(make_step(s % 4, seed=9))
        print(w.n_steps, flush=True)
""")


def test_process_killed_mid_episode_leaves_complete_steps(tmp_path):
    path = tmp_path / "killed.mcap"
    child = subprocess.Popen([sys.executable, "-c", _CHILD.format(tests=str(TESTS), path=str(path))],
                             stdout=subprocess.PIPE, text=True)
    try:
        for line in child.stdout:
            if int(line) >= 2:
                break
        child.send_signal(signal.SIGKILL)  # mid-way through building / writing step 3
    finally:
        child.wait(timeout=60)
    assert child.returncode == -signal.SIGKILL
    reader = EpisodeReader(path)
    assert reader.truncated and reader.summary is None
    assert reader.n_steps >= 2
    for i, back in enumerate(reader.steps()):
        if i < 2:
            assert_same(make_step(i, seed=9), back)
    assert i + 1 == reader.n_steps


def test_info_command_prints_steps_and_fails_on_truncation(small_episode, tmp_path, capsys):
    path, steps = small_episode
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "steps    4" in out and "truncated no" in out and TOPIC_DECISION in out
    assert steps[0].decision.action.label in out
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[:_step_end_offsets(path)[3] - 5])
    assert main(["info", str(cut)]) == 2
    captured = capsys.readouterr()
    assert "steps    2" in captured.out
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "2 complete steps" in err[0] and "Traceback" not in captured.err
    assert main(["info", str(tmp_path / "absent.mcap")]) == 2
    assert "absent.mcap" in capsys.readouterr().err


def test_step_summaries_match_the_records(small_episode):
    path, steps = small_episode
    summaries = EpisodeReader(path).step_summaries()
    assert [s.step for s in summaries] == [s.step for s in steps]
    for s, rec in zip(summaries, steps):
        assert s.action == rec.decision.action.label
        assert s.value == rec.decision.value and s.stop == rec.decision.stop
        assert s.reward == (rec.outcome.reward if rec.outcome else 0.0)
    assert np.isfinite([s.value for s in summaries]).all()


def test_reads_a_schema_v1_episode():
    """Recordings made before schema 2 must stay readable, exactly: this one was the first sample
    episode the tool wrote (kept as test data since the sample in datasets/ was re-recorded)."""
    sample = TESTS / "data" / "schema_v1_search_episode.mcap"
    reader = EpisodeReader(sample)
    assert reader.schema_version == 1 and not reader.truncated
    steps = list(reader.steps())
    assert len(steps) == reader.n_steps > 0
    for rec in steps:
        for g in rec.history:
            assert g.target_points.dtype == np.float64 and g.target_points.shape[1] == 3
    assert sum(len(s.history) for s in steps) > 0


@pytest.mark.parametrize("where", ["opcode", "length", "content"])
@pytest.mark.parametrize("kind", sorted(MCAP_RECORD_KINDS.values()))
def test_one_flipped_byte_in_each_record_kind_is_detected_and_the_rest_read(small_episode,
                                                                           tmp_path, kind, where):
    path, steps = small_episode
    data = path.read_bytes()
    recs = [r for r in mcap_records(data) if MCAP_RECORD_KINDS.get(r[0]) == kind]
    op, pos, length = recs[1] if kind == "Chunk" else recs[0]  # chunk 0 is the config
    at = {"opcode": pos, "length": pos + 1, "content": pos + 9 + length // 2}[where]
    bad = bytearray(data)
    bad[at] ^= 0xFF
    out = tmp_path / "flipped.mcap"
    out.write_bytes(bytes(bad))
    reader = EpisodeReader(out)
    assert reader.truncated, (kind, where)
    assert "corrupt" in reader.cut_reason and "cut off" not in reader.cut_reason, reader.cut_reason
    lost = {0} if kind == "Chunk" and where == "content" else set()
    assert [s.step for s in reader.steps()] == [s.step for s in steps if s.step not in lost]


def test_a_corrupt_config_chunk_is_named_as_corrupt(small_episode, tmp_path):
    path, _ = small_episode
    data = bytearray(path.read_bytes())
    op, pos, length = next(r for r in mcap_records(bytes(data)) if r[0] == 0x06)
    data[pos + 9 + length // 2] ^= 0xFF
    out = tmp_path / "noconfig.mcap"
    out.write_bytes(bytes(data))
    with pytest.raises(RecordingError,
                       match=f"config is unreadable.*chunk at byte {pos} is corrupt"):
        EpisodeReader(out)
