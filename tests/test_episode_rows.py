"""One episode-row schema and one builder: the table ``simulate`` writes is the one ``index``
rebuilds from the recordings, every column; an import's row is rebuilt the same way."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from objcomp_replay.episode_rows import EPISODE_COLUMNS, Tally, episode_row
from objcomp_replay.types import EpisodeConfig, Outcome


def _outcome(success: bool, destination: str = "off_table", bodies: int = 1,
             stopped: bool = False, reward: float = 0.0) -> Outcome:
    return Outcome(success=success, lifted_bodies=list(range(bodies)), destination=destination,
                   reward=reward, stopped=stopped)


def test_tally_counts_every_kind_of_step() -> None:
    tally = Tally.of([_outcome(True, "green_box", reward=0.0), _outcome(True, "red_box", 2, reward=1.0),
                      _outcome(False, reward=0.0), None, _outcome(False, stopped=True)])
    assert (tally.steps, tally.successes, tally.failures) == (5, 2, 1)
    assert (tally.multi_lifts, tally.occluders_removed, tally.reward) == (1, 1, 1.0)


def test_row_has_the_schema_columns_in_order() -> None:
    config = EpisodeConfig(task="search", method="pomdp", suite="search-v1", scene_index=2,
                           seed=5, max_steps=3)
    row = episode_row("e", config, Tally.of([_outcome(True, "green_box")]), stop_reason="x",
                      mcap="e.mcap", timings={"belief": 3.0, "decide": 1.0})
    assert tuple(row)[:len(EPISODE_COLUMNS)] == EPISODE_COLUMNS
    assert row["occluders_removed"] == 1 and row["time_belief_s"] == 3.0


def _same_table(written: pd.DataFrame, rebuilt: pd.DataFrame) -> None:
    assert list(written.columns) == list(rebuilt.columns)
    pd.testing.assert_frame_equal(written.reset_index(drop=True), rebuilt.reset_index(drop=True),
                                  check_exact=True)


def test_simulate_table_equals_index_rebuild(tmp_path: Path) -> None:
    from recording_fixtures import SMALL_MCMC, SMALL_PLANNER

    from objcomp_replay.sim.batch import run_batch
    from objcomp_replay.sim.runner import make_config
    from objcomp_replay.episodes_table import EPISODES_TABLE, read_table
    from objcomp_replay.replay.index import index_folder

    # search, so a move into the green box (occluders_removed) can happen; two steps
    configs = [make_config("search", "max-utility", 1, 4, max_steps=2, width=320, height=240,
                           mcmc=SMALL_MCMC, planner=SMALL_PLANNER)]
    run_batch(configs, tmp_path, rrd=False, progress=False)
    written = read_table(tmp_path / EPISODES_TABLE)
    (tmp_path / EPISODES_TABLE).unlink()
    for row_file in tmp_path.glob("*.row.json"):
        row_file.unlink()
    rebuilt = index_folder(tmp_path).table
    assert set(EPISODE_COLUMNS) <= set(written.columns)
    assert any(c.startswith("time_") for c in written.columns)
    _same_table(written, rebuilt)


def test_import_row_equals_index_rebuild(shared_data: Path, tmp_path: Path) -> None:
    from objcomp_replay.bags import FrameTopics
    from objcomp_replay.sources.bag_import import ImportOptions, import_bag
    from objcomp_replay.episodes_table import EPISODES_TABLE, read_table
    from objcomp_replay.replay.index import index_folder

    topics = FrameTopics(rgb="/camera/rgb/image_raw", depth="/camera/depth_registered/image_raw",
                         info="/camera/rgb/camera_info")
    import_bag(shared_data / "rosbags" / "osd_rgbd_2frames.bag", tmp_path / "bag.mcap",
               ImportOptions(topics=topics, mcmc={"n_samples": 300, "n_ess": 50, "n_start": 10},
                             max_frames=1))
    written = read_table(tmp_path / EPISODES_TABLE)
    rebuilt = index_folder(tmp_path).table
    assert written["stop_reason"].tolist() == ["end of recording"]
    _same_table(written, rebuilt)


@pytest.mark.parametrize("column", EPISODE_COLUMNS)
def test_every_schema_column_is_documented(column: str) -> None:
    docs = (Path(__file__).resolve().parents[1] / "docs" / "architecture.md").read_text()
    assert f"`{column}`" in docs, f"docs/architecture.md does not describe episodes column {column}"
