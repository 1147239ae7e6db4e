"""The execution layer on a real local Ray and on the local pool: same tables, same recordings.

One real Ray instance (num_cpus=2, no dashboard) serves the whole test session. The batches are
small (1 step, 320x240) so the file fits the default test run.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from objcomp_replay.cli import main
from objcomp_replay.sim.batch import run_batch
from objcomp_replay.sim.runner import make_config
from objcomp_replay.execution import Job, LocalBackend, run_jobs
from objcomp_replay.execution.ray_backend import RayBackend
from objcomp_replay.methods import names

METHODS = tuple(names())  # every registered method

REPO = Path(__file__).resolve().parents[1]
SMALL = dict(width=320, height=240, max_steps=1)


def _bit_identity():
    """benchmarks/bit_identity.py: MCAPs compared message by message, wall-clock timings masked."""
    spec = importlib.util.spec_from_file_location("bit_identity", REPO / "benchmarks" / "bit_identity.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def ray_session():
    """A real local Ray for the session. Token auth is off for this private test instance only."""
    import ray

    old = os.environ.get("RAY_AUTH_MODE")
    os.environ["RAY_AUTH_MODE"] = "disabled"
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    # the jobs below are defined in this test module, which Ray's workers cannot import
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    try:
        yield ray
    finally:
        ray.shutdown()
        if old is None:
            os.environ.pop("RAY_AUTH_MODE", None)
        else:
            os.environ["RAY_AUTH_MODE"] = old


def _configs():
    """The 4-method batch on 2 scenes; seeds come from the configs only."""
    return [make_config("search", m, i, 10 + i, **SMALL) for i in (0, 1) for m in METHODS]


def _without_timings(table: pd.DataFrame) -> pd.DataFrame:
    return table[[c for c in table.columns if not c.startswith("time_")]]


@pytest.fixture(scope="session")
def local_batch(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("local1")
    res = run_batch(_configs(), out, workers=1, rrd=False, progress=False)
    assert not res.errors
    return out


def _assert_same_batch(a: Path, b: Path) -> None:
    bit = _bit_identity()
    ta, tb = pd.read_parquet(a / "episodes.parquet"), pd.read_parquet(b / "episodes.parquet")
    assert len(ta) == 2 * len(METHODS)
    assert list(ta.columns) == list(tb.columns)
    assert _without_timings(ta).equals(_without_timings(tb))
    mcaps = sorted(p.name for p in a.glob("*.mcap"))
    assert mcaps == sorted(p.name for p in b.glob("*.mcap")) and len(mcaps) == len(ta)
    for name in mcaps:
        assert bit.same_episode(a / name, b / name) in ("bytes", "timings"), name
    assert not list(b.glob(".incoming-*")) and not list(b.glob(".*.tmp*"))  # nothing half-written


@pytest.mark.slow
def test_batch_identical_on_ray_with_files_shipped_home(ray_session, local_batch, tmp_path):
    out = tmp_path / "ray"
    with RayBackend(workers=2, ship_files=True) as backend:  # as if workers had no shared disk
        res = run_batch(_configs(), out, rrd=False, progress=False, backend=backend)
        workers = {r["worker"] for r in backend.warm_up()}
    assert not res.errors
    assert len(workers) == 2
    _assert_same_batch(local_batch, out)


@pytest.mark.slow
def test_batch_identical_on_two_local_workers(local_batch, tmp_path):
    out = tmp_path / "local2"
    with LocalBackend(2) as backend:
        res = run_batch(_configs(), out, rrd=False, progress=False, backend=backend)
    assert not res.errors
    _assert_same_batch(local_batch, out)


@pytest.mark.slow
def test_folder_counterfactual_verify_and_branch_on_ray(ray_session, local_batch, tmp_path, capsys):
    folder = tmp_path / "recordings"
    folder.mkdir()
    for p in sorted(local_batch.glob("search_*_000_*.mcap"))[:2]:
        (folder / p.name).write_bytes(p.read_bytes())
    tables = {}
    for backend in ("local", "ray"):
        out = tmp_path / f"cf_{backend}.parquet"
        assert main(["counterfactual", str(folder), "--methods", "all", "--out", str(out),
                     "--backend", backend]) == 0
        tables[backend] = pd.read_parquet(out)
    cols = [c for c in tables["local"].columns if c != "decide_s"]
    assert len(tables["local"]) == 2 * len(METHODS)
    assert tables["local"][cols].equals(tables["ray"][cols])

    capsys.readouterr()
    assert main(["verify", "--quiet", "--no-perception", str(folder), "--backend", "ray"]) == 0
    assert capsys.readouterr().out.count("identical") == 2

    branches = {}
    for backend in ("local", "ray"):
        out = tmp_path / f"br_{backend}"
        assert main(["branch", str(folder), "--at", "0", "--method", "max-utility",
                     "--out", str(out), "--backend", backend]) == 0
        branches[backend] = out
    ta = pd.read_parquet(branches["local"] / "branches.parquet")
    tb = pd.read_parquet(branches["ray"] / "branches.parquet")
    assert len(ta) == 2 and _without_timings(ta).equals(_without_timings(tb))
    bit = _bit_identity()
    for p in sorted(branches["local"].glob("*.mcap")):
        assert bit.same_episode(p, branches["ray"] / p.name) in ("bytes", "timings"), p.name


# Jobs for the failure rule. Module-level so a pool process or a Ray actor can run them.

def die_once(marker: Path) -> str:
    """Kill the worker process the first time (a lost worker), succeed the second."""
    if not marker.exists():
        marker.write_text("died")
        os._exit(3)
    return "second attempt"


def raise_once(marker: Path) -> str:
    if not marker.exists():
        marker.write_text("raised")
        raise RuntimeError("transient failure")
    return "second attempt"


def always_raise() -> str:
    raise RuntimeError("broken every time")


def write_file(text: str, out_dir: Path) -> str:
    (out_dir / "sub").mkdir()
    (out_dir / "sub" / "note.txt").write_text(text)
    return text


def _run_failure_jobs(backend, tmp_path: Path) -> tuple[dict, list[str]]:
    """A lost worker beside a job that writes a file, then a transient and a permanent failure
    (two runs, so a pool broken by the lost worker cannot take the failing jobs' first try)."""
    lines: list[str] = []
    lost = [Job("dies", die_once, {"marker": tmp_path / "died"}),
            Job("fine", write_file, {"text": "hello"}, out_dir=tmp_path / "out")]
    failing = [Job("raises", raise_once, {"marker": tmp_path / "raised"}),
               Job("broken", always_raise)]
    results = run_jobs(backend, lost, report=lines.append) + run_jobs(backend, failing,
                                                                      report=lines.append)
    assert [r.name for r in results] == ["dies", "fine", "raises", "broken"]
    return {r.name: r for r in results}, lines


def _check_failure_rule(by_name: dict, lines: list[str], tmp_path: Path) -> None:
    assert by_name["dies"].ok and by_name["dies"].value == "second attempt"
    assert by_name["dies"].attempts == 2
    assert by_name["fine"].ok and (tmp_path / "out" / "sub" / "note.txt").read_text() == "hello"
    assert by_name["raises"].ok and by_name["raises"].attempts == 2
    assert not by_name["broken"].ok and by_name["broken"].attempts == 2
    assert by_name["broken"].error == "RuntimeError: broken every time"
    assert any("dies" in line and "lost worker" in line for line in lines)
    assert any("raises" in line and "RuntimeError: transient failure" in line for line in lines)
    assert all("\n" not in line for line in lines)


@pytest.mark.slow
def test_failed_job_and_lost_worker_are_retried_once_on_ray(ray_session, tmp_path):
    with RayBackend(workers=2, ship_files=True) as backend:
        by_name, lines = _run_failure_jobs(backend, tmp_path)
    _check_failure_rule(by_name, lines, tmp_path)


@pytest.mark.slow
def test_failed_job_and_lost_worker_are_retried_once_in_the_pool(tmp_path):
    with LocalBackend(2) as backend:
        by_name, lines = _run_failure_jobs(backend, tmp_path)
    _check_failure_rule(by_name, lines, tmp_path)


@pytest.mark.slow
def test_missing_ray_is_one_line_with_the_install_command(tmp_path):
    code = ("import sys; sys.modules['ray'] = None\n"  # as on a machine without the extra
            "from objcomp_replay.cli import main\n"
            f"sys.exit(main(['simulate', '--task', 'search', '--method', 'pomdp', '--out', "
            f"{str(tmp_path)!r}, '--backend', 'ray']))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "objcomp-replay simulate: error: the ray backend needs Ray: pip install 'objcomp-replay[ray]'"]
    assert not list(tmp_path.iterdir())


def test_ray_address_needs_the_ray_backend(tmp_path, capsys):
    assert main(["simulate", "--task", "search", "--method", "pomdp", "--out", str(tmp_path),
                 "--ray-address", "auto"]) == 2
    assert "--ray-address needs --backend ray" in capsys.readouterr().err


def test_folder_commands_skip_staging_folders(tmp_path):
    from objcomp_replay.execution.jobs import STAGING_PREFIX
    from objcomp_replay.replay.parallel import episode_paths

    (tmp_path / "a.mcap").write_bytes(b"")
    (tmp_path / f"{STAGING_PREFIX}x1").mkdir()
    (tmp_path / f"{STAGING_PREFIX}x1" / "running.mcap").write_bytes(b"")
    (tmp_path / "branches").mkdir()
    (tmp_path / "branches" / "b.mcap").write_bytes(b"")
    assert [p.relative_to(tmp_path).as_posix() for p in episode_paths(tmp_path)] == [
        "a.mcap", "branches/b.mcap"]


def count_items(path: tuple) -> int:
    return len(path)


def test_map_recordings_passes_non_path_items_and_reports_progress(tmp_path):
    from objcomp_replay.replay.parallel import map_recordings

    seen: list[tuple[int, int, object, str]] = []
    items = [("a.mcap", "b.mcap"), ("c.mcap",)]
    out = map_recordings(count_items, items, progress=lambda *a: seen.append(a))
    assert out == [(("a.mcap", "b.mcap"), 2, ""), (("c.mcap",), 1, "")]
    assert seen == [(1, 2, ("a.mcap", "b.mcap"), ""), (2, 2, ("c.mcap",), "")]


def _ctrl_c_swallowed_by_a_library() -> None:
    """What numpy does with a KeyboardInterrupt raised inside a structured-array comparison."""
    import signal as _signal

    try:
        _signal.raise_signal(_signal.SIGINT)
    except KeyboardInterrupt:
        raise TypeError("Cannot compare structured arrays") from None


def test_a_ctrl_c_that_a_library_turns_into_another_error_still_stops_the_batch(tmp_path):
    """Seen in CI: a Ctrl-C inside numpy came out as TypeError, and the episode was reported as
    failed and retried instead of the batch stopping with the episode kept."""
    from objcomp_replay.execution.jobs import Job, execute

    job = Job(name="swallowed", func=_ctrl_c_swallowed_by_a_library)
    with pytest.raises(KeyboardInterrupt, match="Cannot compare structured"):
        execute(job, shared=True)
    plain = Job(name="plain", func=lambda: (_ for _ in ()).throw(TypeError("no Ctrl-C here")))
    result = execute(plain, shared=True)  # without a Ctrl-C an error stays an error
    assert not result.ok and "no Ctrl-C here" in result.error
