"""The package, its CLI and the seeding helpers."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from objcomp_replay import __version__
from objcomp_replay.cli import main
from objcomp_replay.seeding import stage_rng, stage_seed
from objcomp_replay.types import Frame


def test_version_and_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--version"]) == 0  # main returns every exit code, argparse's included
    assert __version__ in capsys.readouterr().out
    assert main([]) == 0
    assert "COMMAND" in capsys.readouterr().out


def test_console_script_runs() -> None:
    out = subprocess.run([sys.executable, "-m", "objcomp_replay", "--help"], capture_output=True,
                         text=True, check=True)
    assert "objcomp-replay" in out.stdout


def test_bad_option_is_one_line() -> None:
    res = subprocess.run([sys.executable, "-m", "objcomp_replay", "--no-such-option"],
                         capture_output=True, text=True)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1


def test_stage_seed_depends_on_every_coordinate() -> None:
    base = stage_seed(7, 3, "belief")
    assert base == stage_seed(7, 3, "belief")
    assert len({base, stage_seed(8, 3, "belief"), stage_seed(7, 4, "belief"),
                stage_seed(7, 3, "decide")}) == 4
    assert 0 <= base < 2**63
    a = stage_rng(1, 2, "x").random(4)
    np.testing.assert_array_equal(a, stage_rng(1, 2, "x").random(4))


def test_frame_rejects_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match=r"\(4, 5\).*\(4, 6\)"):
        Frame(rgb=np.zeros((4, 5, 3), np.uint8), depth=np.zeros((4, 6), np.float32), K=np.eye(3))
