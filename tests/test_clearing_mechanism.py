"""benchmarks/clearing_mechanism.py counts Best segmentation's stop rule, not a look-alike."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))

from clearing_mechanism import best_composition_offer, wilson  # noqa: E402

from objcomp_replay.episode.step import planner_config  # noqa: E402
from objcomp_replay.methods import decide  # noqa: E402
from objcomp_replay.replay.reader import EpisodeReader  # noqa: E402


def test_the_offer_count_agrees_with_best_segmentations_own_stop(clearing_episode):
    reader = EpisodeReader(clearing_episode)
    config = reader.config
    planner = planner_config(config)
    n = 0
    for rec in reader.steps():
        offer = best_composition_offer(rec.percept, rec.belief, list(rec.history), config.task,
                                       planner)
        d = decide("best-segmentation", rec.belief, rec.percept, list(rec.history), config.task,
                   config=planner)
        assert offer["stop"] == d.stop
        assert offer["best"] == (0.0 if d.stop else d.value) or offer["stop"]
        assert 0 <= offer["graspable"] <= offer["members"]
        n += 1
    assert n > 0


def test_wilson_interval():
    assert wilson(0, 0) == (0.0, 1.0)
    lo, hi = wilson(0, 78)
    assert lo == 0.0 and 0.04 < hi < 0.05
    lo, hi = wilson(5, 10)
    assert lo < 0.5 < hi and abs((0.5 - lo) - (hi - 0.5)) < 1e-12
