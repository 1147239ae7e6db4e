"""Hallucinating hidden objects (paper section 4.4).

Hidden volume of a patch: each of its voxels (patch points voxelised at ``voxel_size``) shades a
frustum along the camera ray, from the voxel to where the ray leaves the workspace box
(``types.Workspace``: floor z = 0, walls, top). A voxel of side s at distance r0 seen from the
camera has cross-section s^2 (r / r0)^2 at distance r, so its hidden volume is
s^2 (r1^3 - r0^3) / (3 r0^2). The paper's density rule then gives, per hypothesis h,
n_h = (n_objects / V_visible) * V_hidden(h) and P(hidden object behind h) =
1 - Phi((1 - n_h) / sqrt(n_h / 4)), with V_visible = 2 d A_C - V_hidden, d the mean height of the
visible patches (their highest point above the table), A_C the workspace floor area and
n_objects the expected number of visible objects under the belief (at least 1). A hidden
object is fully red with the average fraction of visible red objects linearly scaled into
[p_red_low, p_red_high] = [0.2, 0.8] (the paper's rule, ``visible_red_fraction``), so both red
and non-red hidden objects stay possible.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.stats import norm

from ..errors import InputError
from ..types import Belief, Percept, Workspace
from .params import HallucinationParams


def ray_exit_distance(origin: np.ndarray, directions: np.ndarray, ws: Workspace) -> np.ndarray:
    """Distance along unit ``directions`` from ``origin`` to where each ray leaves the box."""
    lo = np.array([ws.x_min, ws.y_min, 0.0])
    hi = np.array([ws.x_max, ws.y_max, ws.z_max])
    d = np.asarray(directions, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_hi = (hi - origin) / d
        t_lo = (lo - origin) / d
    t_exit_axis = np.where(d > 0, t_hi, np.where(d < 0, t_lo, np.inf))
    return t_exit_axis.min(axis=1)


def patch_hidden_volume(points: np.ndarray, camera: np.ndarray, ws: Workspace,
                        voxel_size: float) -> float:
    """Volume hidden behind one patch: the sum of its voxels' frusta to the workspace boundary."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return 0.0
    vox = np.unique(np.floor(pts / voxel_size).astype(np.int64), axis=0)
    centres = (vox + 0.5) * voxel_size
    inside = ((centres[:, 0] >= ws.x_min) & (centres[:, 0] <= ws.x_max)
              & (centres[:, 1] >= ws.y_min) & (centres[:, 1] <= ws.y_max)
              & (centres[:, 2] >= 0.0) & (centres[:, 2] <= ws.z_max))
    centres = centres[inside]
    if len(centres) == 0:
        return 0.0
    ray = centres - camera
    r0 = np.linalg.norm(ray, axis=1)
    good = r0 > 1e-9
    ray, r0 = ray[good], r0[good]
    r1 = ray_exit_distance(camera, ray / r0[:, None], ws)
    r1 = np.maximum(r1, r0)
    return float(np.sum(voxel_size ** 2 * (r1 ** 3 - r0 ** 3) / (3.0 * r0 ** 2)))


def hidden_object_probability(n_expected: np.ndarray) -> np.ndarray:
    """1 - Phi((1 - n) / sqrt(n / 4)): a Gaussian count with mean n reaching one; 0 where n = 0."""
    n = np.asarray(n_expected, np.float64)
    out = np.zeros_like(n)
    pos = n > 0
    out[pos] = norm.sf((1.0 - n[pos]) / np.sqrt(n[pos] / 4.0))
    return out


def visible_red_fraction(belief: Belief, percept: Percept) -> float:
    """The paper's "average fraction of visible red objects": E_c[ (1/|c|) sum_{h in c} r_h ].

    r_h = prod_{i in h} P(patch i red) is the probability that visible hypothesis h is red all
    over; the expectation runs over the belief's compositions c with their weights. 0.5 (no
    information) when there is nothing visible.
    """
    if not belief.hypotheses or len(belief.weights) == 0:
        return 0.5
    p_red = np.array([p.p_red for p in percept.patches], np.float64)
    r = np.array([float(np.prod(p_red[list(h)])) for h in belief.hypotheses])
    per_comp = np.array([r[idx].mean() if len(idx) else 0.0
                         for idx in belief.composition_hypotheses])
    w = np.asarray(belief.weights, np.float64)
    total = float(w.sum())
    return float(np.dot(w, per_comp) / total) if total > 0 else float(per_comp.mean())


def hallucinate(belief: Belief, percept: Percept, workspace: Workspace = Workspace(),
                params: HallucinationParams = HallucinationParams()) -> Belief:
    """The belief with ``hidden_prob`` per hypothesis and ``hidden_p_red`` filled in."""
    if params.voxel_size <= 0:
        raise InputError(f"voxel_size must be positive, got {params.voxel_size}")
    T = np.asarray(percept.T_world_camera, np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError("hallucination needs a finite 4x4 T_world_camera in the percept")
    camera = T[:3, 3]
    patches = percept.patches
    v_patch = np.array([patch_hidden_volume(p.points, camera, workspace, params.voxel_size)
                        for p in patches])
    heights = [float(np.max(np.asarray(p.points)[:, 2])) for p in patches
               if np.asarray(p.points).size]
    d = max(float(np.mean(heights)) if heights else 0.0, 0.0)
    v_total = 2.0 * d * workspace.floor_area
    v_hidden = float(v_patch.sum())
    v_visible = max(v_total - v_hidden, params.min_visible_fraction * v_total)
    n_objects = max(1.0, float(sum(w * len(idx) for w, idx in
                                   zip(belief.weights, belief.composition_hypotheses))))
    density = n_objects / v_visible if v_visible > 0 else 0.0
    v_hyp = np.array([v_patch[list(h)].sum() for h in belief.hypotheses])
    hidden = hidden_object_probability(density * v_hyp)
    red = visible_red_fraction(belief, percept)
    p_red = params.p_red_low + (params.p_red_high - params.p_red_low) * red
    stats = dict(belief.stats)
    stats["hallucination"] = {"d": d, "v_total": v_total, "v_hidden": v_hidden,
                              "v_visible": v_visible, "n_objects": n_objects, "density": density,
                              "patch_hidden_volume": v_patch.tolist(),
                              "visible_red_fraction": red}
    return replace(belief, hidden_prob=hidden, hidden_p_red=float(p_red), stats=stats)


@dataclass
class HiddenParticles:
    """Composition particles with hallucinated hidden objects, for a planner.

    ``composition[k]`` indexes ``Belief.labels``; ``hidden[k, h]`` says a hidden object lies
    behind hypothesis h in particle k (only hypotheses of that composition can hide one);
    ``hidden_red[k, h]`` is its sampled attribute (False where there is no hidden object).
    """

    composition: np.ndarray  # (n_particles,) int64
    hidden: np.ndarray  # (n_particles, H) bool
    hidden_red: np.ndarray  # (n_particles, H) bool


def sample_hidden(belief: Belief, rng: np.random.Generator, n_particles: int) -> HiddenParticles:
    """Draw compositions by weight and, per hypothesis in each, a hidden object and its redness."""
    if belief.hidden_prob is None or belief.hidden_p_red is None:
        raise InputError("the belief was estimated without hallucination (hidden_prob is None)")
    if n_particles < 0:
        raise InputError(f"n_particles must be >= 0, got {n_particles}")
    H = len(belief.hypotheses)
    comp = rng.choice(len(belief.weights), size=n_particles, p=belief.weights)
    member = np.zeros((len(belief.weights), H), bool)
    for c, idx in enumerate(belief.composition_hypotheses):
        member[c, idx] = True
    u_hidden = rng.random((n_particles, H))
    u_red = rng.random((n_particles, H))
    hidden = member[comp] & (u_hidden < belief.hidden_prob[None, :])
    red = hidden & (u_red < belief.hidden_p_red)
    return HiddenParticles(comp.astype(np.int64), hidden, red)
