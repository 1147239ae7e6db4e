"""Plugins cannot break the tool: a re-entrant method plugin, a broken one and the example frame
source (examples/npz_sequence) installed side by side as real distributions.

Each plugin is a project folder with its own pyproject.toml, installed with pip into a temporary
folder (never into the environment running the tests: real ``.dist-info`` with entry points); the
commands run in subprocesses whose PYTHONPATH holds that folder, as for a user who installed them.
"""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from plugin_site import cli as _cli
from plugin_site import env_with as _env
from plugin_site import ok as _ok

ROOT = Path(__file__).resolve().parents[1]
NPZ_PLUGIN = ROOT / "examples" / "npz_sequence"
EPISODE = ROOT / "tests" / "data" / "schema_v1_search_episode.mcap"
BUILTINS = ["best-segmentation", "max-utility", "pomdp", "pomdp-hallucination"]
AGAIN, BROKEN = "max-utility-again", "broken-method"
BROKEN_CAUSE = "RuntimeError: this plugin is broken on purpose"

PYPROJECT = """\
[build-system]
requires = ["setuptools>=77"]
build-backend = "setuptools.build_meta"

[project]
name = "{dist}"
version = "{version}"

[project.entry-points."objcomp_replay.methods"]
{method} = "{module}:METHOD"

[tool.setuptools]
py-modules = ["{module}"]
"""

# wraps a built-in the natural way: get() of it while the plugin's module is imported
REENTRANT = '''
from dataclasses import dataclass

from objcomp_replay.methods import get

BASE = get("max-utility")


@dataclass(frozen=True)
class Again:
    """Maximum utility under another name: every decision is the built-in's."""

    name: str = "max-utility-again"
    hallucinates: bool = False
    colour: tuple = (10, 200, 120)
    order: float = 1.5

    def decide(self, inputs):
        return BASE.decide(inputs)

    def choose(self, model, particles, config, rng, seed):
        return BASE.choose(model, particles, config, rng, seed)


METHOD = Again()
'''

BROKEN_BODY = 'raise RuntimeError("this plugin is broken on purpose")\n'


def _project(root: Path, dist: str, version: str, method: str, module: str, body: str) -> Path:
    root.mkdir(parents=True)
    (root / "pyproject.toml").write_text(PYPROJECT.format(dist=dist, version=version,
                                                          method=method, module=module))
    (root / f"{module}.py").write_text(textwrap.dedent(body))
    return root


def _one_line_exit_2(result: subprocess.CompletedProcess, *parts: str) -> None:
    assert result.returncode == 2, result.stderr[-2000:]
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr, result.stderr
    for part in parts:
        assert part in result.stderr, (part, result.stderr)


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    src = tmp_path_factory.mktemp("plugin-src")
    reentrant = _project(src / "reentrant", "reentrant-plugin", "1.0", AGAIN, "reentrant_plugin",
                         REENTRANT)
    broken = _project(src / "broken", "broken-plugin", "0.3", BROKEN, "broken_plugin",
                      BROKEN_BODY)
    target = tmp_path_factory.mktemp("plugin-site")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--target",
                    str(target), str(reentrant), str(broken), str(NPZ_PLUGIN)],
                   check=True, timeout=600)
    for name in ("reentrant_plugin-1.0.dist-info", "broken_plugin-0.3.dist-info",
                 "objcomp_npz_sequence-0.1.0.dist-info"):
        assert (target / name / "entry_points.txt").is_file(), name
    return target


@pytest.fixture(scope="module")
def env(site: Path) -> dict[str, str]:
    return _env(site)


@pytest.mark.slow
def test_the_listing_shows_every_plugin_with_its_origin_and_the_broken_one_why(
        env: dict[str, str]) -> None:
    result = _cli(env, "plugins")
    _one_line_exit_2(result, "1 of", "broken", "broken-plugin 0.3", BROKEN_CAUSE)
    rows = {tuple(line.split()[:3]): line for line in result.stdout.splitlines()
            if line.split() and line.split()[0] in ("method", "segmenter", "source")}
    for name in BUILTINS:
        assert rows[("method", name, "built-in")].endswith(" ok")
    for name in ("surface", "colour", "masks"):
        assert ("segmenter", name, "built-in") in rows
    for name in ("bag", "frames", "osd"):
        assert ("source", name, "built-in") in rows
    assert " reentrant-plugin 1.0 " in rows[("method", AGAIN, "reentrant-plugin")]
    assert rows[("method", AGAIN, "reentrant-plugin")].endswith(" ok")
    assert rows[("method", BROKEN, "broken-plugin")].endswith(f" broken: {BROKEN_CAUSE}")
    npz = rows[("source", "npz-sequence", "objcomp-npz-sequence")]
    assert " objcomp-npz-sequence 0.1.0 " in npz and npz.endswith(" ok")
    assert "--option rgb=..." in result.stdout  # a source's own settings follow its line

    sources = _ok(_cli(env, "plugins", "sources"))  # no broken source: exit 0
    assert "npz-sequence" in sources.stdout and "max-utility" not in sources.stdout


@pytest.mark.slow
def test_every_built_in_runs_the_reentrant_plugin_runs_and_the_broken_one_fails_alone(
        env: dict[str, str], tmp_path: Path) -> None:
    from objcomp_replay.replay.reader import EpisodeReader

    runs = {}
    for method in [*BUILTINS, AGAIN]:
        out = tmp_path / method
        _ok(_cli(env, "simulate", "--task", "search", "--method", method, "--scenes", "1",
                 "--max-steps", "1", "--seed", "4", "--out", out, "--no-rrd", "--quiet"))
        table = pd.read_parquet(out / "episodes.parquet")
        assert list(table["method"]) == [method] and table["steps"].iloc[0] == 1
        summary = EpisodeReader(out / table["mcap"].iloc[0]).summary
        runs[method] = (float(table["reward"].iloc[0]), summary["actions"])
    assert runs[AGAIN] == runs["max-utility"]  # the wrapper decides as the built-in

    _one_line_exit_2(_cli(env, "simulate", "--task", "search", "--method", BROKEN, "--scenes",
                          "1", "--out", tmp_path / "broken"),
                     f"method {BROKEN!r} from distribution broken-plugin 0.3", BROKEN_CAUSE)
    assert not (tmp_path / "broken").exists()
    _one_line_exit_2(_cli(env, "counterfactual", EPISODE, "--methods", f"max-utility,{BROKEN}",
                          "--out", tmp_path / "cf.parquet"), "broken-plugin 0.3", BROKEN_CAUSE)
    helped = _ok(_cli(env, "branch", "--help"))  # lists the names without importing plugins
    assert BROKEN in helped.stdout and AGAIN in helped.stdout


def _npz_from_episode(path: Path, n: int) -> dict[str, np.ndarray]:
    """The first ``n`` frames of a recorded simulated episode, written as an npz sequence."""
    from objcomp_replay.replay.reader import EpisodeReader

    frames = [rec.frame for _, rec in zip(range(n), EpisodeReader(EPISODE).steps())]
    arrays = {"rgb": np.stack([f.rgb for f in frames]),
              "depth": np.stack([f.depth for f in frames]).astype(np.float32),
              "K": frames[0].K, "poses": np.stack([f.T_world_camera for f in frames]),
              "stamps": np.array([f.stamp for f in frames])}
    np.savez_compressed(path, **arrays)
    return arrays


@pytest.mark.slow
def test_a_source_plugin_imports_a_session_that_verify_and_counterfactual_accept(
        env: dict[str, str], tmp_path: Path) -> None:
    from objcomp_replay.replay.reader import EpisodeReader

    npz = tmp_path / "session.npz"
    arrays = _npz_from_episode(npz, 2)
    out = tmp_path / "runs" / "session.mcap"
    _ok(_cli(env, "import", "--source", "npz-sequence", npz, "--out", out, "--method", AGAIN,
             "--task", "search", "--samples", "300", "--seed", "2", "--quiet"))
    reader = EpisodeReader(out)
    steps = list(reader.steps())
    assert reader.config.suite == "source:npz-sequence:session" and len(steps) == 2
    assert reader.config.method == AGAIN and reader.summary["source_file"] == "session.npz"
    for i, rec in enumerate(steps):
        np.testing.assert_array_equal(rec.frame.rgb, arrays["rgb"][i])
        np.testing.assert_array_equal(np.round(rec.frame.depth * 1000),
                                      np.round(arrays["depth"][i] * 1000))
        np.testing.assert_allclose(rec.frame.T_world_camera, arrays["poses"][i])
        assert rec.frame.stamp == arrays["stamps"][i] and rec.percept.n_patches > 1

    _ok(_cli(env, "verify", out))  # exit 0 only when every recorded decision re-runs identically
    cf_path = tmp_path / "cf.parquet"
    _ok(_cli(env, "counterfactual", out, "--methods", f"{AGAIN},max-utility,pomdp",
             "--out", cf_path))
    cf = pd.read_parquet(cf_path)
    assert set(cf["method"]) == {AGAIN, "max-utility", "pomdp"}
    mine = cf[cf["method"] == AGAIN]
    assert len(mine) == 2 and mine["agrees"].all()
    assert (cf[cf["method"] == "max-utility"]["agrees"]).all()  # the wrapper is the built-in

    compared = _ok(_cli(env, "compare", out.parent))
    assert AGAIN in compared.stdout

    _one_line_exit_2(_cli(env, "import", "--source", "npz-sequence", tmp_path / "missing.npz",
                          "--out", tmp_path / "x.mcap"), "missing.npz")
    np.savez(tmp_path / "bad.npz", rgb=arrays["rgb"], K=arrays["K"])
    _one_line_exit_2(_cli(env, "import", "--source", "npz-sequence", tmp_path / "bad.npz",
                          "--out", tmp_path / "x.mcap"), "bad.npz: no 'depth' array")
    assert not (tmp_path / "x.mcap").exists()


def test_the_npz_reader_checks_every_array_before_any_frame_is_perceived(tmp_path: Path) -> None:
    """The example source's reader in process (imported from its folder): units, per-frame
    intrinsics, poses, and one InputError naming the array at fault."""
    from objcomp_replay.errors import InputError

    sys.path.insert(0, str(NPZ_PLUGIN))
    try:
        from objcomp_npz_sequence import NpzFrames
    finally:
        sys.path.remove(str(NPZ_PLUGIN))
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (3, 4, 5, 3), dtype=np.uint8)
    mm = rng.integers(0, 3000, (3, 4, 5)).astype(np.uint16)
    K = np.stack([np.array([[500.0 + i, 0, 2], [0, 500, 2], [0, 0, 1]]) for i in range(3)])
    path = tmp_path / "mm.npz"
    np.savez(path, rgb=rgb, depth=mm, K=K, stamps=np.array([1.0, 1.5, 2.0]))
    frames = NpzFrames.open(path, max_frames=2)
    assert frames.n_frames == 2 and frames.poses is None
    second = frames.load(1)
    np.testing.assert_array_equal(np.round(second.depth * 1000).astype(np.uint16), mm[1])
    assert second.K[0, 0] == 501.0 and second.stamp == 1.5 and second.T_world_camera is None
    pose = np.eye(4)
    pose[:3, 3] = [0.1, 0.0, 0.8]
    assert np.array_equal(NpzFrames.open(path, camera_pose=pose).load(2).T_world_camera, pose)

    bad_pose = np.broadcast_to(np.eye(4) * 2, (3, 4, 4))
    for arrays, message in (
            ({"rgb": rgb[..., :2], "depth": mm, "K": K}, "rgb must be (N, H, W, 3) uint8"),
            ({"rgb": rgb, "depth": mm[:2], "K": K}, "depth must be (3, 4, 5) like rgb"),
            ({"rgb": rgb, "depth": mm, "K": K[:2]}, "K must be (3, 3) or (3, 3, 3)"),
            ({"rgb": rgb, "depth": mm, "K": K, "poses": bad_pose}, "pose 0: the camera pose is not"),
            ({"rgb": rgb, "depth": mm, "K": K, "stamps": np.zeros(2)}, "stamps must be 3 finite"),
            ({"rgb": rgb, "depth": -mm.astype(np.float32), "K": K}, "depth has negative values")):
        np.savez(tmp_path / "bad.npz", **arrays)
        with pytest.raises(InputError, match=re.escape(message)):
            NpzFrames.open(tmp_path / "bad.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(InputError, match="junk.npz is not a readable .npz file"):
        NpzFrames.open(tmp_path / "junk.npz")
    np.savez(tmp_path / "posed.npz", rgb=rgb, depth=mm, K=K, poses=np.broadcast_to(pose, (3, 4, 4)))
    with pytest.raises(InputError, match="has poses of its own"):
        NpzFrames.open(tmp_path / "posed.npz", camera_pose=pose)
