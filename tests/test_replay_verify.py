"""verify: recordings reproduce bit for bit; an altered stored decision is caught and named."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from objcomp_replay.cli import main
from objcomp_replay.replay.reader import EpisodeReader
from objcomp_replay.replay.verify import verify_episode
from objcomp_replay.methods import names
from objcomp_replay.types import TASKS
from recorders import McapEpisodeWriter
from recording_fixtures import record_episode

METHODS = tuple(names())  # every registered method


def rewrite_with(src: Path, dst: Path, change) -> Path:
    """Copy a recording through the writer, passing each StepRecord through ``change``."""
    reader = EpisodeReader(src)
    with McapEpisodeWriter(dst, reader.config) as writer:
        for rec in reader.steps():
            writer.write_step(change(rec))
        if reader.summary is not None:
            writer.write_summary(reader.summary)
    return dst


def test_verify_passes_on_recording(search_episode, capsys):
    assert main(["verify", str(search_episode)]) == 0
    out = capsys.readouterr().out
    assert "identical" in out and "DIFFERS" not in out
    result = verify_episode(search_episode)
    n = EpisodeReader(search_episode).n_steps
    assert result.ok and len(result.steps) == n >= 2
    assert all(s.ok and s.stage == "" for s in result.steps)


def test_verify_passes_on_planning_method(clearing_episode):
    result = verify_episode(clearing_episode)
    assert result.ok, result.summary_line()


def test_verify_fails_on_altered_decision(search_episode, tmp_path, capsys):
    def alter(rec):
        if rec.step != 1:
            return rec
        d = rec.decision
        values = np.asarray(d.values, dtype=np.float64).copy()
        values[0] += 0.125
        return replace(rec, decision=replace(d, value=d.value + 0.125, values=values))

    altered = rewrite_with(search_episode, tmp_path / "altered.mcap", alter)
    assert main(["verify", str(altered)]) == 1
    out = capsys.readouterr().out
    assert "DIFFERS at step 1 (decision)" in out
    assert "decision.value" in out
    result = verify_episode(altered)
    assert [s.ok for s in result.steps][:2] == [True, False]
    assert result.first_failure.step == 1


def test_verify_fails_on_altered_action(search_episode, tmp_path, capsys):
    def alter(rec):
        if rec.step != 0:
            return rec
        d = rec.decision
        other = next(a for a in d.candidates if a != d.action)
        return replace(rec, decision=replace(d, action=other))

    altered = rewrite_with(search_episode, tmp_path / "altered_action.mcap", alter)
    assert main(["verify", "--quiet", str(altered)]) == 1
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert "DIFFERS at step 0 (decision): decision.action" in line


def test_verify_catches_a_one_ulp_belief_change(search_episode, tmp_path):
    def alter(rec):
        if rec.step != 0:
            return rec
        w = rec.belief.weights.copy()
        w[0] = np.nextafter(w[0], 2.0)  # the smallest possible change
        return replace(rec, belief=replace(rec.belief, weights=w))

    altered = rewrite_with(search_episode, tmp_path / "b.mcap", alter)
    result = verify_episode(altered, exact=True)
    first = result.first_failure
    assert first.step == 0 and first.stage == "belief"
    assert first.differences[0].startswith("belief.weights: 1 of")
    # the default comparison accepts one ulp (as another CPU gives) but never calls it bit-identical
    tolerant = verify_episode(altered)
    assert tolerant.ok and not tolerant.bit_identical and not tolerant.steps[0].bit_identical
    assert tolerant.deviation.max_where == "belief.weights" and tolerant.deviation.n_forgiven >= 1


def _folder_of_two(search_episode, clearing_episode, tmp_path) -> Path:
    folder = tmp_path / "two"
    folder.mkdir()
    for p in (search_episode, clearing_episode):
        (folder / p.name).write_bytes(p.read_bytes())
    return folder


def test_verify_folder(search_episode, clearing_episode, tmp_path, capsys):
    folder = _folder_of_two(search_episode, clearing_episode, tmp_path)
    assert main(["verify", "--quiet", "--no-perception", str(folder)]) == 0
    out = capsys.readouterr().out
    assert out.count("identical") == 2 and "2 recording(s)" in out


@pytest.mark.slow
def test_verify_folder_in_parallel_processes(search_episode, clearing_episode, tmp_path, capsys):
    folder = _folder_of_two(search_episode, clearing_episode, tmp_path)
    (folder / "junk.mcap").write_bytes(b"not a recording")
    assert main(["verify", "--quiet", "--no-perception", "--workers", "2", str(folder)]) == 2
    cap = capsys.readouterr()
    assert cap.out.count("identical") == 2
    assert "junk.mcap" in cap.err and len(cap.err.strip().splitlines()) == 1


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
@pytest.mark.parametrize("method", METHODS)
def test_verify_every_method_and_task(task, method, tmp_path):
    from objcomp_replay.replay.counterfactual import counterfactual_episode

    path = record_episode(tmp_path, task, method, max_steps=3, scene=1, seed=7)
    result = verify_episode(path)
    assert result.ok, result.summary_line()
    table = counterfactual_episode(path, list(METHODS)).table
    own = table[table["method"] == method]
    assert len(own) == len(result.steps) and own["agrees"].all()
    assert list(own["action"]) == [s.action for s in result.steps]


@pytest.mark.slow
def test_sample_episode_still_verifies():
    """The committed sample was made by this code; a failure means perception, belief or planning
    changed since: regenerate it (commands in datasets/episodes/README.md) if that was intended."""
    samples = sorted((Path(__file__).resolve().parents[1] / "datasets" / "episodes").glob("*.mcap"))
    assert samples, "no sample episode in datasets/episodes/ (see its README)"
    for path in samples:
        result = verify_episode(path)
        assert result.ok, result.summary_line()


@pytest.mark.slow
def test_the_sample_episode_on_another_cpu_is_identical_within_tolerance_and_not_bit_for_bit():
    """What a colleague's machine sees: the sample recorded on one x86-64 CPU re-computes with
    floats equal in every discrete output and in all but the last digits. verify accepts it and
    says how close it was; --exact would not. (On the recording machine the replay is
    bit-identical and the phrase says so: both verdicts are accepted here.)"""
    path = sorted((Path(__file__).resolve().parents[1] / "datasets" / "episodes").glob("*.mcap"))[0]
    result = verify_episode(path)
    assert result.ok
    phrase = result.identity_phrase()
    if result.bit_identical:
        assert phrase == "bit-identical"
    else:
        assert phrase.startswith("identical within 1e-09 (decisions equal;")
        assert result.deviation.max_rel < 1e-9
        exact = verify_episode(path, exact=True)
        assert not exact.ok and exact.first_failure is not None


def test_tolerant_comparison_forgives_last_digit_floats_only():
    import numpy as np

    from objcomp_replay.replay.differences import Comparison, array_difference, value_difference

    a = np.array([0.09731986004965842, 1.0, np.nan, np.inf])
    b = a.copy()
    b[0] = 0.09731986004965854
    assert array_difference("x", a, b) is not None  # exact by default
    cmp = Comparison.for_verify()
    assert array_difference("x", a, b, cmp) is None
    assert cmp.n_forgiven == 1 and 0 < cmp.max_rel < 1e-14 and cmp.max_where == "x"
    # beyond the tolerance, NaN moved, an infinity's sign, integers and labels: never forgiven
    far = a.copy()
    far[1] = 1.0 + 1e-6
    moved_nan = a.copy()
    moved_nan[2], moved_nan[1] = 1.0, np.nan
    neg_inf = a.copy()
    neg_inf[3] = -np.inf
    for other in (far, moved_nan, neg_inf):
        assert array_difference("x", a, other, Comparison.for_verify()) is not None
    assert array_difference("labels", np.array([0, 1]), np.array([0, 2]), Comparison.for_verify())
    assert value_difference("action", "grasp h1", "grasp h2", Comparison.for_verify())
    assert value_difference("value", 2.5, 2.5 + 1e-15, Comparison.for_verify()) is None
    assert value_difference("value", 2.5, 2.5 + 1e-15, Comparison.for_verify(exact=True))
