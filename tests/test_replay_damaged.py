"""Truncated and corrupt recordings: one clear line, non-zero exit, complete steps still processed."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from objcomp_replay.cli import main
from objcomp_replay.replay.reader import EpisodeReader


def step_end_offsets(path: Path) -> list[int]:
    """Byte offsets just after each step's chunk: the writer ends a chunk at every step."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        ends = sorted(ci.chunk_start_offset + ci.chunk_length for ci in summary.chunk_indexes)
    return ends


@pytest.fixture()
def truncated(search_episode, tmp_path) -> Path:
    """The recording cut in the middle of its last step's chunk: all earlier steps complete."""
    data = search_episode.read_bytes()
    ends = step_end_offsets(search_episode)
    cut = (ends[-3] + ends[-2]) // 2  # inside the chunk before the last one
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[:cut])
    return path


@pytest.fixture()
def corrupt(search_episode, tmp_path) -> Path:
    """One byte flipped in the middle of the last step's chunk (CRC mismatch)."""
    data = bytearray(search_episode.read_bytes())
    ends = step_end_offsets(search_episode)
    pos = (ends[-3] + ends[-2]) // 2
    data[pos] ^= 0xFF
    path = tmp_path / "corrupt.mcap"
    path.write_bytes(bytes(data))
    return path


def _one_error_line(capsys, command: str) -> tuple[str, str]:
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1, cap.err
    assert err[0].startswith(f"objcomp-replay {command}: error:")
    assert "Traceback" not in cap.err
    return cap.out, err[0]


@pytest.mark.parametrize("damage", ["truncated", "corrupt"])
def test_verify_damaged_processes_complete_steps(damage, request, search_episode, capsys):
    path = request.getfixturevalue(damage)
    complete = EpisodeReader(path).n_steps
    assert 1 <= complete < EpisodeReader(search_episode).n_steps
    assert main(["verify", "--no-perception", str(path)]) == 2
    out, err = _one_error_line(capsys, "verify")
    assert out.count(": identical") == complete
    assert f"{complete} complete step" in err


@pytest.mark.parametrize("damage", ["truncated", "corrupt"])
def test_counterfactual_damaged_writes_complete_steps(damage, request, tmp_path, capsys):
    path = request.getfixturevalue(damage)
    complete = EpisodeReader(path).n_steps
    out = tmp_path / "cf.csv"
    assert main(["counterfactual", str(path), "--methods", "max-utility,best-segmentation",
                 "--out", str(out)]) == 2
    _one_error_line(capsys, "counterfactual")
    table = pd.read_csv(out)
    assert sorted(table["step"].unique()) == list(range(complete))


def test_not_an_episode_and_missing_file(tmp_path, capsys):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an mcap file at all")
    for command in (["verify", str(junk)],
                    ["counterfactual", str(junk), "--methods", "pomdp", "--out",
                     str(tmp_path / "t.csv")],
                    ["branch", str(junk), "--at", "0", "--method", "pomdp", "--out",
                     str(tmp_path / "b")],
                    ["verify", str(tmp_path / "missing.mcap")]):
        assert main(command) == 2
        _, err = _one_error_line(capsys, command[0])
        assert "junk.mcap" in err or "missing.mcap" in err
