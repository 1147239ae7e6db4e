"""The pair log-odds scale tau of the belief (``MCMCParams.pair_logit_scale``): applied, exact,
off by default, and chosen for real frames only (benchmarks/belief_calibration.py)."""

from __future__ import annotations

import json
from dataclasses import asdict, replace

import numpy as np
import pytest

from objcomp_replay.belief import MCMCParams, exact, sample_compositions
from objcomp_replay.belief.params import REAL_FRAME_PAIR_LOGIT_SCALE, real_frame_params
from objcomp_replay.belief.synthetic import random_graph
from objcomp_replay.errors import InputError
from objcomp_replay.perception.config import DEFAULT_REAL_PAIR_MODEL

LONG = MCMCParams(n_samples=20000, n_ess=2000, t_max=1 << 20)
TV_BOUND = 0.06  # as tests/test_belief_sampler.py


def tempered(p: np.ndarray, tau: float) -> np.ndarray:
    """P(c = 1) whose log-odds are tau times those of p."""
    return 1.0 / (1.0 + np.exp(-tau * (np.log(p) - np.log1p(-p))))


def test_one_connection_marginal_is_the_tempered_probability() -> None:
    # two patches, one connection: every step redraws it with P1/(P1+P0) = sigmoid(tau logit p)
    p = np.array([[0.999, 0.9], [0.9, 0.999]])
    e = np.array([[0, 1]])
    for tau, want in ((1.0, 0.9), (0.5, 0.75)):
        res = sample_compositions(p, e, params=replace(LONG, pair_logit_scale=tau), seed=1)
        same = float(np.mean(res.labels[:, 0] == res.labels[:, 1]))
        assert abs(same - want) < 0.02, (tau, same)


@pytest.mark.parametrize("seed,n,tau", [(4, 5, 0.5), (5, 6, 1.6)])
def test_tempered_sampler_matches_exact_law_of_tempered_probabilities(seed: int, n: int,
                                                                       tau: float) -> None:
    rng = np.random.default_rng(seed)
    p, e = random_graph(rng, n, 10)
    law = exact.partition_distribution(tempered(p, tau), e)
    res = sample_compositions(p, e, params=replace(LONG, pair_logit_scale=tau), seed=seed)
    tv = exact.total_variation(law, exact.empirical_distribution(res.labels))
    assert tv < TV_BOUND, f"tempered sampler TV {tv:.3f}"
    # the untempered law is far from it: the check above can tell the two apart
    assert exact.total_variation(law, exact.partition_distribution(p, e)) > 2 * TV_BOUND


def test_scale_one_is_the_paper_chain_bit_for_bit() -> None:
    p, e = random_graph(np.random.default_rng(7), 8, 14)
    params = MCMCParams(n_samples=500, n_ess=50, n_start=20)
    a = sample_compositions(p, e, params=params, seed=3)
    b = sample_compositions(p, e, params=replace(params, pair_logit_scale=1.0), seed=3)
    c = sample_compositions(p, e, params=replace(params, pair_logit_scale=0.7), seed=3)
    assert np.array_equal(a.labels, b.labels)
    assert MCMCParams().pair_logit_scale == 1.0  # simulated episodes and old recordings
    assert not np.array_equal(a.labels, c.labels)


def test_recorded_settings_without_the_field_replay_with_scale_one() -> None:
    from objcomp_replay.episode.step import mcmc_params
    from objcomp_replay.types import EpisodeConfig

    old = {k: v for k, v in asdict(MCMCParams()).items() if k != "pair_logit_scale"}
    cfg = EpisodeConfig(task="clearing", method="max-utility", suite="bag:x.bag", scene_index=0,
                        seed=0, max_steps=1, width=640, height=480, camera_noise=False, mcmc=old)
    assert mcmc_params(cfg).pair_logit_scale == 1.0


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_scale_is_refused(bad: float) -> None:
    p, e = random_graph(np.random.default_rng(0), 4, 4)
    with pytest.raises(InputError, match="pair_logit_scale"):
        sample_compositions(p, e, params=replace(MCMCParams(), pair_logit_scale=bad))


def test_real_frame_setting_is_the_one_the_model_card_records() -> None:
    meta = json.loads(DEFAULT_REAL_PAIR_MODEL.with_name("pair_model_real.meta.json").read_text())
    chosen = meta["belief_calibration"]["pair_logit_scale"]
    assert REAL_FRAME_PAIR_LOGIT_SCALE == chosen
    assert real_frame_params().pair_logit_scale == chosen
    assert real_frame_params(MCMCParams(n_samples=77)).n_samples == 77  # others pass through


def test_imports_record_the_real_frame_scale_where_the_real_model_scores(monkeypatch) -> None:
    from pathlib import Path

    from objcomp_replay.bags import FrameTopics
    from objcomp_replay.sources.bag_import import ImportOptions, make_real_config
    from objcomp_replay.belief import params as belief_params

    # a value other than 1 so that the wiring, not the default, is what the test sees
    monkeypatch.setattr(belief_params, "REAL_FRAME_PAIR_LOGIT_SCALE", 0.8)
    topics = FrameTopics(rgb="/rgb", depth="/depth", info="/info")

    def scale(has_pose: bool | None, **mcmc: float) -> float:
        cfg = make_real_config(Path("s.bag"), ImportOptions(topics=topics, mcmc=dict(mcmc)), 1,
                               640, 480, has_pose=has_pose)
        return cfg.mcmc["pair_logit_scale"]

    assert scale(False) == 0.8 and scale(None) == 0.8  # surface patches, real-frame model
    assert scale(True) == 1.0  # a posed frame gets colour-edge patches and the sim model
    assert scale(False, pair_logit_scale=1.3) == 1.3  # an explicit setting wins
