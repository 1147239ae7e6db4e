"""A batch on a real two-node Ray cluster reached by its explicit head address (issue 26, item 9).

The test starts a head (``ray start --head``) and a second node (``ray start --address``), each
with one CPU of its own, on this machine and with token authentication on (Ray 2.61's default,
with a token made for the test, so nothing else can join or drive it), then runs ``simulate``'s batch from a
separate driver process with ``--ray-address HOST:PORT``. It checks that the episodes ran on
both nodes and that the table and recordings equal the local backend's, and that a driver with
the wrong token gets one line naming the fix. Nodes run with ``--block`` in their own process
groups and are ended by process group at the end, never by ``ray stop`` (which would end every
Ray on the machine). The nodes are given 127.0.0.1, but Ray 2.61 registers a multi-node cluster
under the machine's own address (``ray._private.services.resolve_ip_for_localhost``; the switch
that keeps loopback, ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0``, refuses a second node). So the
whole cluster and its drivers run inside a network namespace of the test's own (``ip netns``)
whose only interface is loopback: there the machine's own address is 127.0.0.1, and no packet
of the test reaches any address but loopback.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pandas as pd
import pytest

from tests.test_execution import _bit_identity, _without_timings

# a two-node Ray cluster in its own network namespace: a minute of start-up and tear-down
pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
RAY = Path(sys.executable).with_name("ray")
CONFIGS = ("from objcomp_replay.sim.runner import make_config\n"
           "configs = [make_config('search', m, i, 20 + i, width=320, height=240, max_steps=1)"
           " for i in (0, 1) for m in ('best-segmentation', 'max-utility')]\n")
DRIVER = CONFIGS + """
import json, sys
from pathlib import Path
from objcomp_replay.sim.batch import run_batch
from objcomp_replay.execution.ray_backend import RayBackend
from objcomp_replay.errors import InputError

try:
    backend = RayBackend(address=sys.argv[1])
except InputError as exc:
    print(json.dumps({"error": str(exc)}))
    sys.exit(2)
with backend:
    nodes = {w["worker"]: w["node"] for w in backend.warm_up()}
    ran = []
    run = backend.run
    def watched(jobs):  # which worker ran which episode, as the backend reports it
        for i, result in run(jobs):
            ran.append(result.worker)
            yield i, result
    backend.run = watched
    res = run_batch(configs, Path(sys.argv[2]), rrd=False, progress=False, backend=backend)
print(json.dumps({"nodes": nodes, "ran": ran, "errors": res.errors}))
"""
NODE_TIMEOUT_S = 90
DRIVER_TIMEOUT_S = 600


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _end(proc: subprocess.Popen) -> None:
    """End a node: SIGTERM to its group (Ray drains), SIGKILL to what is left after 40 s."""
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    try:
        proc.wait(timeout=40)
    except subprocess.TimeoutExpired:
        pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait(timeout=10)


def _netns_prefix() -> list[str]:
    """``ip netns exec NS`` of the module's namespace (created by the ``netns`` fixture)."""
    return ["ip", "netns", "exec", NETNS]


NETNS = f"objcomp-ray-{os.getpid()}"


def _env(tmp: Path, token_file: Path) -> dict[str, str]:
    env = dict(os.environ, RAY_AUTH_MODE="token", RAY_AUTH_TOKEN_PATH=str(token_file),
               RAY_USAGE_STATS_ENABLED="0",
               PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
               NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    env.pop("RAY_ADDRESS", None)
    return env


def _wait_cpus(address: str, cpus: int, env: dict[str, str]) -> None:
    probe = ("import ray, sys, time\n"
             "end = time.monotonic() + 75\n"
             "while True:\n"  # the head's raylet registers a few seconds after its GCS opens
             "    try:\n"
             "        ray.init(address=sys.argv[1], log_to_driver=False)\n"
             "        break\n"
             "    except ConnectionError:\n"
             "        ray.shutdown()\n"
             "        assert time.monotonic() < end, 'the head does not answer'\n"
             "        time.sleep(2)\n"
             "while ray.cluster_resources().get('CPU', 0) < int(sys.argv[2]):\n"
             "    assert time.monotonic() < end, ray.cluster_resources()\n"
             "    time.sleep(0.5)\n")
    proc = subprocess.run([*_netns_prefix(), sys.executable, "-c", probe, address, str(cpus)], env=env,
                          timeout=NODE_TIMEOUT_S, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]


@pytest.fixture(scope="module")
def netns():
    """A network namespace with loopback only, for the cluster and its drivers (root, iproute2:
    CI runs as root and `make setup` installs iproute2)."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("a two-node Ray cluster is tested in a network namespace: needs root and "
                    "iproute2's ip")
    subprocess.run(["ip", "netns", "add", NETNS], check=True, timeout=30)
    try:
        subprocess.run([*_netns_prefix(), "ip", "link", "set", "lo", "up"], check=True, timeout=30)
        yield NETNS
    finally:
        subprocess.run(["ip", "netns", "delete", NETNS], timeout=30)


@pytest.fixture(scope="module")
def cluster(netns):
    """(head address, env with the cluster's token) of a running two-node cluster."""
    if not RAY.exists():
        pytest.skip("the ray command line is not installed (the ray extra)")
    # a short folder: Ray's session sockets must fit the 107-byte limit of a unix socket path
    tmp = Path(tempfile.mkdtemp(prefix="rc-"))
    token = tmp / "auth_token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    env = _env(tmp, token)
    port = _free_port()
    address = f"127.0.0.1:{port}"
    common = ["--num-cpus", "1", "--block", "--disable-usage-stats", "--node-ip-address",
              "127.0.0.1", "--object-store-memory", str(200 * 1024 * 1024)]
    nodes = []
    try:
        nodes.append(subprocess.Popen(
            [*_netns_prefix(), str(RAY), "start", "--head", "--port", str(port), "--include-dashboard=false",
             "--temp-dir", str(tmp / "ray"), *common], env=env, start_new_session=True,
            stdout=subprocess.DEVNULL, stderr=open(tmp / "head.log", "w")))
        _wait_cpus(address, 1, env)
        nodes.append(subprocess.Popen(
            [*_netns_prefix(), str(RAY), "start", "--address", address, *common], env=env,
            start_new_session=True, stdout=subprocess.DEVNULL,
            stderr=open(tmp / "node2.log", "w")))
        _wait_cpus(address, 2, env)
        yield address, env, tmp
    finally:
        for proc in reversed(nodes):
            _end(proc)
        shutil.rmtree(tmp, ignore_errors=True)


def _drive(address: str, out: Path, env: dict[str, str]) -> tuple[int, dict]:
    proc = subprocess.run([*_netns_prefix(), sys.executable, "-c", DRIVER, address, str(out)],
                          env=env,
                          capture_output=True, text=True, timeout=DRIVER_TIMEOUT_S, cwd=REPO)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    assert lines, proc.stderr[-3000:]
    return proc.returncode, json.loads(lines[-1])


def test_batch_spreads_over_two_nodes_and_equals_the_local_backend(cluster, tmp_path):
    from objcomp_replay.sim.batch import run_batch

    address, env, _ = cluster
    code, report = _drive(address, tmp_path / "ray", env)
    assert code == 0 and report["errors"] == [], report
    assert len(set(report["nodes"].values())) == 2  # one actor per node (one CPU each)
    ran_on = {report["nodes"][w] for w in report["ran"]}
    assert len(report["ran"]) == 4 and len(ran_on) == 2, report  # both nodes ran episodes
    scope: dict = {}
    exec(CONFIGS, scope)  # the same configs, on the local pool
    local = tmp_path / "local"
    assert not run_batch(scope["configs"], local, workers=1, rrd=False, progress=False).errors
    ta = pd.read_parquet(local / "episodes.parquet")
    tb = pd.read_parquet(tmp_path / "ray" / "episodes.parquet")
    assert len(ta) == 4 and list(ta.columns) == list(tb.columns)
    assert _without_timings(ta).equals(_without_timings(tb))
    bit = _bit_identity()
    names = sorted(p.name for p in local.glob("*.mcap"))
    assert names == sorted(p.name for p in (tmp_path / "ray").glob("*.mcap")) and len(names) == 4
    for name in names:
        assert bit.same_episode(local / name, tmp_path / "ray" / name) in ("bytes", "timings")


def test_wrong_token_is_one_line_with_the_fix(cluster, tmp_path):
    address, env, tmp = cluster
    wrong = tmp / "wrong_token"
    wrong.write_text(secrets.token_hex(32))
    wrong.chmod(0o600)
    code, report = _drive(address, tmp_path / "out", dict(env, RAY_AUTH_TOKEN_PATH=str(wrong)))
    assert code == 2
    message = report["error"]
    assert len(message.splitlines()) == 1
    assert f"Ray at {address} refused this machine's authentication token" in message
    assert "ray get-auth-token" in message and "RAY_AUTH_TOKEN_PATH" in message
    code, report = _drive(address, tmp_path / "out2", dict(env, RAY_AUTH_MODE="disabled"))
    assert code == 2 and "RAY_AUTH_MODE=disabled here sends none" in report["error"]
