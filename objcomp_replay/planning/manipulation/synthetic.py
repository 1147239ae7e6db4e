"""Hand-built percepts and beliefs from box-shaped patches, for tests and benchmarks.

Planning must be checked on scenes whose right answer is known, and benchmarked at paper-like sizes
without running perception and MCMC first. Each patch here is an axis-aligned box seen from above:
its points cover the top face (and a band of the sides), its image boundary is its rectangle's
perimeter, and where two rectangles touch the higher one is the nearer surface (it occludes the
lower one). The result is a real ``Percept``/``Belief`` pair that the planner treats like any other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from objcomp_replay.belief.labelling import canonical_labels
from objcomp_replay.errors import InputError
from objcomp_replay.types import Belief, Patch, Percept

PIXEL = 0.002  # metres of boundary per "pixel" in the synthetic boundary counts


@dataclass(frozen=True)
class BoxPatch:
    """An axis-aligned box patch: xy rectangle, top height and colour probability."""

    x0: float
    y0: float
    x1: float
    y1: float
    z_top: float
    p_red: float = 0.1
    z_bottom: float = 0.0


def _box_points(b: BoxPatch, spacing: float) -> np.ndarray:
    xs = np.arange(b.x0 + spacing / 2, b.x1, spacing)
    ys = np.arange(b.y0 + spacing / 2, b.y1, spacing)
    if xs.size == 0:
        xs = np.array([(b.x0 + b.x1) / 2])
    if ys.size == 0:
        ys = np.array([(b.y0 + b.y1) / 2])
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    top = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, b.z_top)]
    return top


def _shared_length(a: BoxPatch, b: BoxPatch, eps: float) -> float:
    """Length of the border along which two rectangles touch (0 when apart)."""
    ox = min(a.x1, b.x1) - max(a.x0, b.x0)
    oy = min(a.y1, b.y1) - max(a.y0, b.y0)
    if ox < -eps or oy < -eps:
        return 0.0
    if abs(ox) <= eps:  # touching along a vertical edge
        return max(oy, 0.0)
    if abs(oy) <= eps:
        return max(ox, 0.0)
    return 2.0 * (max(ox, 0) + max(oy, 0))  # overlapping rectangles: share the overlap's outline


def look_at(position: Sequence[float], target: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """T_world_camera of a camera at ``position`` looking at ``target`` (OpenCV axes, world z up)."""
    pos = np.asarray(position, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - pos
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:  # looking straight down
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, pos
    return T


DEFAULT_CAMERA = (0.0, -0.45, 0.55)  # a Kinect-like view from the front and above


def make_percept(boxes: Sequence[BoxPatch], *, spacing: float = 0.004, eps: float = 1e-6,
                 pair_prob: np.ndarray | None = None,
                 camera: Sequence[float] = DEFAULT_CAMERA) -> Percept:
    """A Percept with one patch per box and boundary/occluding pixel counts.

    ``pair_prob`` defaults to 0.5 for every pair; candidate edges are the touching pairs.
    """
    n = len(boxes)
    if n == 0:
        raise InputError("a synthetic percept needs at least one box")
    bnd = np.zeros((n, n + 1), dtype=np.int64)
    occl = np.zeros((n, n + 1), dtype=np.int64)
    for i, a in enumerate(boxes):
        perimeter = 2.0 * ((a.x1 - a.x0) + (a.y1 - a.y0))
        used = 0
        for j, b in enumerate(boxes):
            if i == j:
                continue
            px = int(round(_shared_length(a, b, eps) / PIXEL))
            bnd[i, j] = px
            used += px
            if b.z_top > a.z_top + 1e-9:
                occl[i, j] = px
        bnd[i, n] = max(int(round(perimeter / PIXEL)) - used, 0)
    patches = []
    for i, b in enumerate(boxes):
        pts = _box_points(b, spacing)
        den = bnd[i].sum()
        patches.append(Patch(index=i, n_pixels=int(pts.shape[0]), points=pts,
                             centroid=pts.mean(axis=0), normal=np.array([0.0, 0.0, 1.0]),
                             mean_rgb=np.array([0.8, 0.1, 0.1]) if b.p_red > 0.5 else np.array([0.2, 0.3, 0.8]),
                             p_red=float(b.p_red), area_m2=float((b.x1 - b.x0) * (b.y1 - b.y0)),
                             occlusion=float(occl[i].sum() / den) if den else 0.0))
    edges = np.array([(i, j) for i in range(n) for j in range(i + 1, n) if bnd[i, j] > 0],
                     dtype=np.int64).reshape(-1, 2)
    if pair_prob is None:
        pair = np.full((n, n), 0.5)
    else:
        pair = np.asarray(pair_prob, dtype=np.float64)
        if pair.shape != (n, n):
            raise InputError(f"pair_prob must be ({n}, {n}), got {pair.shape}")
    pair = np.clip((pair + pair.T) / 2.0, 1e-6, 1.0 - 1e-6)
    return Percept(patch_labels=np.full((4, 4), -1, dtype=np.int32), patches=patches,
                   pair_prob=pair, edges=edges, T_world_camera=look_at(camera),
                   boundary_pixels=bnd, occluding_pixels=occl)


def pile(n_x: int = 4, n_y: int = 3, *, seed: int = 0, cell: float = 0.035,
         red_share: float = 0.3) -> tuple[list[BoxPatch], np.ndarray]:
    """A grid of touching box patches of random heights and colours, with random pair priors.

    Paper-like clutter for benchmarks: neighbours may or may not belong together (P(c_ij = 1)
    uniform in [0.05, 0.95] for touching pairs, 0.05 otherwise).
    """
    rng = np.random.default_rng(seed)
    boxes = []
    for i in range(n_x):
        for j in range(n_y):
            x0 = (i - n_x / 2) * cell
            y0 = (j - n_y / 2) * cell
            shrink = rng.uniform(0.0, 0.3) * cell
            red = rng.random() < red_share
            boxes.append(BoxPatch(x0, y0, x0 + cell - (shrink if i == n_x - 1 else 0.0),
                                  y0 + cell - (shrink if j == n_y - 1 else 0.0),
                                  float(rng.uniform(0.02, 0.07)),
                                  p_red=float(rng.uniform(0.85, 0.99) if red else rng.uniform(0.01, 0.15))))
    n = len(boxes)
    pair = np.full((n, n), 0.05)
    for a in range(n):
        for b in range(a + 1, n):
            if _shared_length(boxes[a], boxes[b], 1e-6) > 0:
                pair[a, b] = pair[b, a] = rng.uniform(0.05, 0.95)
    return boxes, pair


def canonical(labels: Sequence[int]) -> np.ndarray:
    """Relabel in order of first appearance (the Belief's canonical form,
    ``belief.labelling.canonical_labels``)."""
    return canonical_labels(np.asarray(labels, dtype=np.int64))[0]


def make_belief(labellings: Sequence[Sequence[int]], weights: Sequence[float] | None = None, *,
                hidden_prob: Sequence[float] | None = None, hidden_p_red: float | None = None
                ) -> Belief:
    """A Belief over explicit compositions (one labelling per composition, merged if equal)."""
    if not labellings:
        raise InputError("a belief needs at least one composition")
    w_in = np.ones(len(labellings)) if weights is None else np.asarray(weights, dtype=np.float64)
    merged: dict[tuple[int, ...], float] = {}
    for lab, w in zip(labellings, w_in):
        key = tuple(canonical(lab).tolist())
        merged[key] = merged.get(key, 0.0) + float(w)
    labels = np.array(list(merged.keys()), dtype=np.int32)
    weights_arr = np.array(list(merged.values()))
    weights_arr = weights_arr / weights_arr.sum()
    hyp_index: dict[tuple[int, ...], int] = {}
    comp_h = []
    for lab in labels:
        members = []
        for v in range(int(lab.max()) + 1):
            h = tuple(int(p) for p in np.flatnonzero(lab == v))
            members.append(hyp_index.setdefault(h, len(hyp_index)))
        comp_h.append(np.array(sorted(members), dtype=np.int64))
    hyps = list(hyp_index.keys())
    hp = np.zeros(len(hyps))
    for c, members in enumerate(comp_h):
        hp[members] += weights_arr[c]
    n = labels.shape[1]
    same = np.zeros((n, n))
    for c, lab in enumerate(labels):
        same += weights_arr[c] * (lab[:, None] == lab[None, :])
    hidden = None
    if hidden_prob is not None:
        hidden = np.asarray(hidden_prob, dtype=np.float64)
        if hidden.shape != (len(hyps),):
            raise InputError(f"hidden_prob needs one value per hypothesis ({len(hyps)})")
    return Belief(labels=labels, weights=weights_arr, hypotheses=hyps, composition_hypotheses=comp_h,
                  hypothesis_prob=hp, same_object=same, hidden_prob=hidden, hidden_p_red=hidden_p_red)
