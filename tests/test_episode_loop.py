"""The closed loop end to end: a real simulated episode, recorded, read back by three readers."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from objcomp_replay.sim.batch import run_batch, summarise
from objcomp_replay.episode.step import moved_points
from objcomp_replay.sim.runner import make_config, run_episode
from objcomp_replay.errors import InputError
from objcomp_replay.types import Frame, Patch, Percept

SMALL = dict(width=320, height=240, max_steps=2)


@pytest.fixture(scope="module")
def search_episode(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("episode")
    # pinned to a v1 scene (not the evaluation default) so the expected episode below stays put
    config = make_config("search", "max-utility", 0, 3, suite="search-v1", **SMALL)
    return run_episode(config, out), out


def test_episode_records_every_step(search_episode) -> None:
    from objcomp_replay.replay.reader import EpisodeReader

    result, out = search_episode
    # seed 3: a grasp, then max-utility stops (deterministic: the same seed gives the same episode)
    assert result.steps == 2 and result.stop_reason == "method stopped"
    assert result.mcap_path.is_file() and result.rrd_path.is_file()
    assert result.stop_reason
    assert result.timings["record"] > 0  # measured after the write, so only in the result
    reader = EpisodeReader(result.mcap_path)
    steps = list(reader.steps())
    assert [s.step for s in steps] == list(range(result.steps))
    assert reader.config.method == "max-utility" and reader.config.seed == 3
    assert [s.decision.action.label for s in steps] == result.actions
    assert [s.outcome.reward for s in steps] == result.rewards
    for s in steps:
        assert s.frame.rgb.shape == (240, 320, 3)
        assert s.percept.n_patches == s.belief.n_patches
        assert np.isclose(s.belief.weights.sum(), 1.0)
        assert len(s.decision.candidates) == len(s.decision.values)
        assert {"render", "perceive", "belief", "decide"} <= set(s.timings)
        assert s.sim_state is not None
    # the history grows by exactly the executed grasps
    executed = [s for s in steps if not s.outcome.stopped]
    for i, s in enumerate(steps):
        assert len(s.history) == sum(1 for p in steps[:i] if not p.outcome.stopped)
    assert sum(1 for s in executed) == result.successes + result.failures


def test_episode_opens_in_mcap_and_rosbags(search_episode) -> None:
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    result, _ = search_episode
    with open(result.mcap_path, "rb") as fh:
        reader = make_reader(fh, validate_crcs=True)
        topics = {ch.topic for ch in reader.get_summary().channels.values()}
        n = sum(1 for _ in reader.iter_messages())
    assert n > 0 and any("image" in t for t in topics)
    with AnyReader([result.mcap_path]) as bag:
        types = {c.msgtype for c in bag.connections}
        assert "sensor_msgs/msg/Image" in types
        assert sum(1 for _ in bag.messages()) == n


def test_episode_opens_in_reruns_mcap_importer(search_episode, tmp_path: Path,
                                               rerun_mcap_convert) -> None:
    from rerun.chunk import RrdReader

    result, _ = search_episode
    proc = rerun_mcap_convert(result.mcap_path, tmp_path / "imported.rrd")
    assert proc.returncode == 0 and "error" not in proc.stderr.lower(), proc.stderr
    columns: dict[str, set] = {}
    for chunk in RrdReader(tmp_path / "imported.rrd").stream():
        columns.setdefault(chunk.entity_path, set()).update(chunk.to_record_batch().schema.names)
    assert any("Image:buffer" in names for names in columns.values())
    assert any("DepthImage:buffer" in names for names in columns.values())


def test_episode_rrd_has_a_step_per_frame(search_episode) -> None:
    import rerun as rr

    result, _ = search_episode
    rows: dict[str, int] = {}
    for chunk in rr.chunk.RrdReader(str(result.rrd_path)).stream():
        rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    for entity in ("/world/camera/image/rgb", "/world/camera/image/depth",
                   "/world/camera/image/patches", "/world/camera/cloud",
                   "/world/camera/image/compositions/top1", "/decision/action_values"):
        assert rows.get(entity) == result.steps, (entity, rows.get(entity))
    assert rows.get("/series/belief/ess") == result.steps + 1  # a static line style + a point a step


def test_same_seed_same_decisions(search_episode, tmp_path: Path) -> None:
    result, _ = search_episode
    again = run_episode(result.config, tmp_path, rrd=False)
    assert again.actions == result.actions
    assert again.rewards == result.rewards
    assert again.stop_reason == result.stop_reason


def test_batch_table_and_summary(tmp_path: Path) -> None:
    configs = [make_config("clearing", m, 1, 1, width=320, height=240, max_steps=1)
               for m in ("best-segmentation", "max-utility")]
    res = run_batch(configs, tmp_path, workers=1, rrd=False, progress=False)
    assert not res.errors
    table = pd.read_parquet(tmp_path / "episodes.parquet")
    assert list(table["method"]) == ["best-segmentation", "max-utility"]
    assert {"reward", "steps", "successes", "failures", "time_belief_s"} <= set(table.columns)
    summary = summarise(table)
    assert set(summary["method"]) == {"best-segmentation", "max-utility"}
    assert (summary["episodes"] == 1).all()


def test_bad_options_are_rejected_before_any_work() -> None:
    with pytest.raises(InputError, match="unknown method"):
        make_config("search", "greedy", 0, 0)
    with pytest.raises(InputError, match="max-steps"):
        make_config("search", "pomdp", 0, 0, max_steps=0)


@pytest.mark.parametrize("argv, needle", [
    pytest.param(["--task", "search", "--method", "pomdp", "--scenes", "0", "--out", "x"],
                 "--scenes", marks=pytest.mark.slow),
    pytest.param(["--task", "search", "--method", "pomdp", "--scenes", "1", "--first", "9999",
                  "--out", "x"], "outside suite", marks=pytest.mark.slow),
    (["--task", "cooking", "--method", "pomdp", "--out", "x"], "invalid choice"),
])
def test_simulate_cli_errors_are_one_line(argv: list[str], needle: str, tmp_path: Path) -> None:
    res = subprocess.run([sys.executable, "-m", "objcomp_replay", "simulate", *argv],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr


def test_moved_points_are_the_patches_whose_depth_changed() -> None:
    depth = np.full((4, 6), 1.0, np.float32)
    labels = np.array([[0, 0, 0, 1, 1, 1]] * 4, np.int32)

    def patch(i: int) -> Patch:
        pts = np.full((3, 3), float(i))
        return Patch(index=i, n_pixels=12, points=pts, centroid=pts[0], normal=np.array([0, 0, 1.]),
                     mean_rgb=np.zeros(3), p_red=0.0, area_m2=0.0, occlusion=0.0)

    percept = Percept(patch_labels=labels, patches=[patch(0), patch(1)], pair_prob=np.eye(2),
                      edges=np.zeros((0, 2), np.int64), T_world_camera=np.eye(4))
    before = Frame(rgb=np.zeros((4, 6, 3), np.uint8), depth=depth, K=np.eye(3))
    after_depth = depth.copy()
    after_depth[:, 3:] = 0.0  # patch 1 vanished (lifted away)
    after_depth[0, 0] = 0.9  # one pixel of patch 0 changed: not enough to count as moved
    after = Frame(rgb=before.rgb, depth=after_depth, K=np.eye(3))
    pts = moved_points(percept, before, after)
    np.testing.assert_array_equal(pts, np.full((3, 3), 1.0))
