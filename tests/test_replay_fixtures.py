"""Recordings the replay tests share, made by the episode loop itself (small: 320x240, 2-3 steps).

Not a conftest (that file is the lead's): the replay test modules import these fixtures. Small
MCMC and planner settings keep a step well under a second on a loaded two-core machine; they are
recorded in the episode config, so replays use them too.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from objcomp_replay.belief import MCMCParams
from objcomp_replay.planning.policies import PlannerConfig

SMALL_MCMC = MCMCParams(n_samples=300, n_ess=50, n_start=10, t_max=8192)
SMALL_PLANNER = PlannerConfig(horizon=3, width=3, n_particles=60, iterations=4)


def record_episode(out_dir: Path, task: str, method: str, *, max_steps: int = 3, scene: int = 0,
                   seed: int = 0, rrd: bool = False) -> Path:
    """Simulate and record one small episode; returns its MCAP path."""
    from objcomp_replay.episode.runner import make_config, run_episode

    config = make_config(task, method, scene, seed, max_steps=max_steps, width=320, height=240,
                         mcmc=SMALL_MCMC, planner=SMALL_PLANNER)
    return run_episode(config, out_dir, rrd=rrd).mcap_path


@pytest.fixture(scope="session")
def episode_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("replay_episodes")


@pytest.fixture(scope="session")
def search_episode(episode_dir) -> Path:
    """A 3-step object-search episode run by max-utility (the default-run recording)."""
    return record_episode(episode_dir, "search", "max-utility")


@pytest.fixture(scope="session")
def clearing_episode(episode_dir) -> Path:
    """A 2-step table-clearing episode run by pomdp (planner seeds matter here)."""
    return record_episode(episode_dir, "clearing", "pomdp", max_steps=2)
