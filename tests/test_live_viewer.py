"""Live viewing (issue 26, item 8): ``simulate --connect ADDR`` streams each episode to a running
Rerun server as it runs, with the blueprint its file gets, and still writes the files.

The server is Rerun's own: ``rerun --save FILE`` listens for SDK connections on a port of
127.0.0.1 and writes everything it receives to FILE, which is read back with
``rerun.chunk.RrdReader`` after the server ends.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from objcomp_replay.cli import main
from recorders import rerun_blueprint as bp
from recorders.rerun_live import reachable
from recorders.rerun_recorder import live_url

TINY = ["--task", "search", "--method", "max-utility", "--max-steps", "2",
        "--resolution", "320x240", "--quiet", "--seed", "3"]


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture()
def server(tmp_path: Path):
    """``rerun --save`` on a free port of 127.0.0.1; yields (port, the file it writes)."""
    exe = Path(sys.executable).with_name("rerun")
    if not exe.exists():
        pytest.skip("the rerun command line is not installed")
    port, saved = _free_port(), tmp_path / "received.rrd"
    home = tmp_path / "rerun-home"
    env = dict(os.environ, XDG_CONFIG_HOME=str(home / "cfg"), XDG_DATA_HOME=str(home / "data"),
               XDG_CACHE_HOME=str(home / "cache"), BROWSER="/bin/true")
    proc = subprocess.Popen([str(exe), "--bind", "127.0.0.1", "--port", str(port), "--save",
                             str(saved)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, start_new_session=True)
    try:
        end = time.monotonic() + 60
        while not reachable(f"rerun+http://127.0.0.1:{port}/proxy", 0.5):
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < end, "the rerun server did not open its port"
            time.sleep(0.2)
        yield port, saved, proc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)  # it finishes the file on Ctrl-C
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def _stop(proc: subprocess.Popen) -> None:
    os.killpg(proc.pid, signal.SIGINT)
    proc.wait(timeout=30)


def _rows(path: Path) -> tuple[Counter, int, int]:
    """Rows per entity over every recording in the file, the number of recordings and of
    blueprints."""
    rows: Counter = Counter()
    reader = RrdReader(path)
    recordings = reader.recordings()
    for store in recordings:
        for chunk in reader.stream(store=store):
            rows[chunk.entity_path] += chunk.num_rows
    return rows, len(recordings), len(reader.blueprints())


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_simulate_streams_every_episode_to_a_running_viewer(server, tmp_path: Path) -> None:
    port, saved, proc = server
    out = tmp_path / "out"
    assert main(["simulate", *TINY, "--scenes", "2", "--workers", "2", "--out", str(out),
                 "--connect", f"127.0.0.1:{port}"]) == 0
    files = sorted(out.glob("*.rrd"))
    assert len(files) == 2 and len(list(out.glob("*.mcap"))) == 2  # the files as before
    _stop(proc)
    live, n_live, live_blueprints = _rows(saved)
    assert n_live == 2  # one recording per episode
    on_disk = Counter()
    for f in files:
        rows, _, blueprints = _rows(f)
        on_disk.update(rows)
        assert blueprints == 2  # opening layout + the zoomed one at the end
    # everything each worker wrote to its files arrived at the viewer, both episodes
    for entity in (bp.RGB, bp.CLOUD, bp.PATCHES, bp.CANDIDATES, f"{bp.SERIES}/reward/total"):
        assert live[f"/{entity}"] == on_disk[f"/{entity}"] > 0, entity
    assert live_blueprints == 4  # each episode's two layouts, as in its file


def test_connect_to_no_viewer_is_one_line_before_any_work(tmp_path: Path, capsys) -> None:
    port = _free_port()  # nothing listens there
    assert main(["simulate", *TINY, "--out", str(tmp_path / "o"),
                 "--connect", f"127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"no Rerun viewer answers at 127.0.0.1:{port}" in err[0]
    assert "--viewer" in err[0]
    assert not (tmp_path / "o").exists() or not list((tmp_path / "o").glob("*.mcap"))
    assert main(["simulate", *TINY, "--out", str(tmp_path / "o"), "--connect", "nowhere"]) == 2
    assert "is not a viewer address" in capsys.readouterr().err


def test_live_url_forms() -> None:
    assert live_url("127.0.0.1:9876") == "rerun+http://127.0.0.1:9876/proxy"
    assert live_url("9000") == "rerun+http://127.0.0.1:9000/proxy"
    assert live_url("rerun+http://h:1/proxy") == "rerun+http://h:1/proxy"
