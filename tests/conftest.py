"""Shared fixtures; tests needing ../shared/data skip with a reason where it is absent."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

# The local Ray the tests start runs without token authentication (a private test instance, never
# a shared cluster). Ray 2.61 reads this when `ray` is imported (2.60 read it at ray.init), so it
# is set here, before any test module imports ray; subprocesses inherit it.
os.environ.setdefault("RAY_AUTH_MODE", "disabled")

# The Ctrl-C tests need SIGINT to reach Python as KeyboardInterrupt, in this process and in the
# processes it starts. A shell starts a background job (`make test &`, nohup without job control)
# with SIGINT ignored, an ignored signal stays ignored across exec, and Python then installs no
# handler: four tests failed that way in a fresh-clone run started in the background. Restoring
# Python's handler here gives every process the tests start (xdist workers included) the default
# disposition, as from a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("OBJCOMP_SHARED_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data folder not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def rerun_mcap_convert(tmp_path_factory: pytest.TempPathFactory):
    """Convert an .mcap with Rerun's own MCAP importer (`rerun mcap convert`), as a user would.

    Rerun's CLI writes analytics files under the home folder on first run: point it at a
    temporary folder so tests leave nothing behind.
    """
    import shutil
    import subprocess
    import sys

    exe = Path(sys.executable).with_name("rerun")
    cli = str(exe) if exe.exists() else shutil.which("rerun")
    if not cli:
        pytest.skip("the rerun command line is not installed")
    home = tmp_path_factory.mktemp("rerun-home")
    env = dict(os.environ, XDG_CONFIG_HOME=str(home / "cfg"), XDG_DATA_HOME=str(home / "data"))

    def convert(mcap_path: Path, out: Path) -> subprocess.CompletedProcess:
        return subprocess.run([cli, "mcap", "convert", str(mcap_path), "-o", str(out),
                               "--application-id", "objcomp-replay"],
                              capture_output=True, text=True, env=env, timeout=120)

    return convert


@pytest.fixture(scope="session")
def episode_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder of the small simulated recordings the replay tests share."""
    return tmp_path_factory.mktemp("replay_episodes")


@pytest.fixture(scope="session")
def search_episode(episode_dir: Path) -> Path:
    """A 3-step object-search episode run by max-utility (the default-run recording)."""
    from recording_fixtures import record_episode

    return record_episode(episode_dir, "search", "max-utility")


@pytest.fixture(scope="session")
def clearing_episode(episode_dir: Path) -> Path:
    """A 2-step table-clearing episode run by pomdp (planner seeds matter here)."""
    from recording_fixtures import record_episode

    return record_episode(episode_dir, "clearing", "pomdp", max_steps=2)
