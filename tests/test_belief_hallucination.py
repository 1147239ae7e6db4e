"""Hidden-object hallucination (paper section 4.4): volumes, the 1 - Phi rule, particles."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from objcomp_replay.belief import MCMCParams, estimate_belief, hallucinate, sample_hidden
from objcomp_replay.belief.composition import make_belief
from objcomp_replay.belief.hallucination import (hidden_object_probability, patch_hidden_volume,
                                                 ray_exit_distance)
from objcomp_replay.belief.synthetic import box_patch, percept_from
from objcomp_replay.errors import InputError
from objcomp_replay.types import Workspace

WS = Workspace()


def test_ray_exit_distance_hits_floor_and_walls() -> None:
    o = np.array([0.0, 0.0, 1.0])
    d = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    t = ray_exit_distance(o, d, WS)
    assert t[0] == pytest.approx(1.0)  # to the floor z = 0
    assert t[1] == pytest.approx(0.2)  # to the wall x = 0.2


def test_hidden_volume_of_a_flat_patch_seen_from_far_above_is_area_times_height() -> None:
    # camera 20 m up: rays are almost vertical, the shadow is a prism of the patch down to the floor
    side, z = 0.04, 0.1
    xy = np.stack(np.meshgrid(np.linspace(-0.02, 0.0199, 40), np.linspace(-0.02, 0.0199, 40)), -1)
    pts = np.column_stack([xy.reshape(-1, 2), np.full(1600, z)])
    v = patch_hidden_volume(pts, np.array([0.0, 0.0, 20.0]), WS, voxel_size=0.005)
    assert v == pytest.approx(side * side * z, rel=0.05)
    # one voxel below a near camera: the frustum formula s^2 (r1^3 - r0^3) / (3 r0^2)
    s = 0.01
    v1 = patch_hidden_volume(np.array([[0.001, 0.001, 0.101]]), np.array([0.005, 0.005, 1.0]),
                             WS, voxel_size=s)
    r0, r1 = 1.0 - 0.105, 1.0
    assert v1 == pytest.approx(s * s * (r1 ** 3 - r0 ** 3) / (3 * r0 ** 2), rel=1e-9)
    assert patch_hidden_volume(np.array([[1.0, 1.0, 0.1]]), np.array([0, 0, 1.0]), WS, 0.01) == 0


def test_one_minus_phi_rule() -> None:
    n = np.array([0.0, 0.2, 1.0, 3.0])
    p = hidden_object_probability(n)
    assert p[0] == 0.0 and p[2] == pytest.approx(0.5)
    assert p[1] == pytest.approx(1 - norm.cdf(0.8 / np.sqrt(0.05)))
    assert np.all(np.diff(p) > 0)


def _scene(p_red: float = 1.0):
    rng = np.random.default_rng(1)
    # a tall patch (hides much) and a low one, camera looking down at an angle from the side
    patches = [box_patch(0, np.array([0.0, 0.0, 0.15]), 0.05, rng, p_red=p_red),
               box_patch(1, np.array([0.1, 0.1, 0.01]), 0.02, rng, p_red=p_red)]
    pc = percept_from(patches, np.full((2, 2), 0.5), np.zeros((0, 2), np.int64))
    pc.T_world_camera[:3, 3] = [-0.4, 0.0, 0.6]
    return pc


def test_hallucinate_fills_probabilities_and_redness() -> None:
    pc = _scene(p_red=1.0)
    b = make_belief(np.array([[0, 1]]), np.array([1.0]), stats={}, seed=0)
    h = hallucinate(b, pc, WS)
    st = h.stats["hallucination"]
    assert h.hidden_prob.shape == (2,) and h.hidden_p_red == pytest.approx(0.8)
    assert st["v_total"] == pytest.approx(2 * np.mean([0.15, 0.01]) * WS.floor_area)
    vh = np.array(st["patch_hidden_volume"])
    assert vh[0] > 10 * vh[1] > 0
    i_tall = h.hypotheses.index((0,))
    i_low = h.hypotheses.index((1,))
    assert h.hidden_prob[i_tall] > h.hidden_prob[i_low]
    n_i = st["density"] * vh[0]
    assert h.hidden_prob[i_tall] == pytest.approx(1 - norm.cdf((1 - n_i) / np.sqrt(n_i / 4)))
    assert hallucinate(b, _scene(p_red=0.0), WS).hidden_p_red == pytest.approx(0.2)


def test_sample_hidden_frequencies_and_determinism() -> None:
    comps = np.array([[0, 0, 1], [0, 1, 2]])
    b = make_belief(comps, np.array([0.25, 0.75]), stats={}, seed=0)
    b.hidden_prob = np.linspace(0.1, 0.9, len(b.hypotheses))
    b.hidden_p_red = 0.3
    a = sample_hidden(b, np.random.default_rng(0), 40000)
    again = sample_hidden(b, np.random.default_rng(0), 40000)
    assert np.array_equal(a.hidden, again.hidden) and np.array_equal(a.composition,
                                                                     again.composition)
    assert abs(np.mean(a.composition == 1) - 0.75) < 0.01
    for c, idx in enumerate(b.composition_hypotheses):
        rows = a.composition == c
        outside = np.setdiff1d(np.arange(len(b.hypotheses)), idx)
        assert not a.hidden[rows][:, outside].any()
        assert np.allclose(a.hidden[rows][:, idx].mean(axis=0), b.hidden_prob[idx], atol=0.02)
    assert abs(a.hidden_red[a.hidden].mean() - 0.3) < 0.01
    assert not a.hidden_red[~a.hidden].any()
    b.hidden_prob = None
    with pytest.raises(InputError, match="hallucination"):
        sample_hidden(b, np.random.default_rng(0), 5)


def test_estimate_belief_with_hallucination() -> None:
    pc = _scene()
    b = estimate_belief(pc, hallucinate=True, params=MCMCParams(n_samples=50, n_start=4), seed=2)
    assert b.hidden_prob is not None and len(b.hidden_prob) == len(b.hypotheses)
    assert np.all((b.hidden_prob >= 0) & (b.hidden_prob <= 1))
