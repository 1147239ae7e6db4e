"""The step core is sim-free: replaying or importing a real session never loads pybullet."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

SIM_MODULES = ("pybullet", "pybullet_data", "objcomp_replay.sim")


def _loaded_after(code: str) -> list[str]:
    """The simulator modules present in a fresh interpreter's sys.modules after running ``code``."""
    probe = code + f"\nimport json, sys\nprint(json.dumps([m for m in {SIM_MODULES!r} if m in sys.modules]))"
    out = subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


# each case is a fresh interpreter importing the module (2-4 s): the quick loop (`make
# test-quick`) keeps the step core; lint-imports checks the same layers statically
SLOW = pytest.mark.slow


@pytest.mark.parametrize("module", [
    pytest.param("objcomp_replay.replay.verify", marks=SLOW),
    "objcomp_replay.episode.step",
    pytest.param("objcomp_replay.sources.bag_import", marks=SLOW),
    pytest.param("objcomp_replay.tasks", marks=SLOW),
    pytest.param("objcomp_replay.replay.counterfactual", marks=SLOW),
    pytest.param("objcomp_replay.episode.loop", marks=SLOW),
    pytest.param("objcomp_replay.sources.importer", marks=SLOW),
    pytest.param("objcomp_replay.sources.folder", marks=SLOW),
    pytest.param("objcomp_replay.sources.rosbag", marks=SLOW),
    pytest.param("objcomp_replay.sources.osd", marks=SLOW),
    pytest.param("objcomp_replay.sources.outcomes", marks=SLOW),
    pytest.param("objcomp_replay.perception.segmenters", marks=SLOW)])
def test_replay_and_import_modules_do_not_import_the_simulator(module: str) -> None:
    assert _loaded_after(f"import {module}") == []


def test_the_live_loop_does_import_the_simulator() -> None:
    """The probe itself works: the sim loop is the one place that needs pybullet."""
    assert "pybullet" in _loaded_after("import objcomp_replay.sim.runner")


@pytest.mark.slow
def test_import_bag_and_verify_of_a_real_session_load_no_simulator(shared_data: Path,
                                                                   tmp_path: Path) -> None:
    out = tmp_path / "real.mcap"
    code = f"""
from pathlib import Path
from objcomp_replay.bags import FrameTopics
from objcomp_replay.sources.bag_import import ImportOptions, import_bag
from objcomp_replay.replay.verify import verify_episode
topics = FrameTopics(rgb="/camera/rgb/image_raw", depth="/camera/depth_registered/image_raw",
                     info="/camera/rgb/camera_info")
import_bag(Path({str(shared_data / 'rosbags' / 'osd_rgbd_2frames.bag')!r}), Path({str(out)!r}),
           ImportOptions(topics=topics, mcmc={{"n_samples": 200, "n_ess": 20, "n_start": 10}},
                         max_frames=1), table=False)
assert verify_episode(Path({str(out)!r})).ok
"""
    assert _loaded_after(code) == []
    assert out.stat().st_size > 0
