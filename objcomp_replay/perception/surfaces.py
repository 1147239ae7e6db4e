"""Surface patches: regions that follow surfaces (faces of boxes, sides of cylinders), not colour.

Used for real frames (``PerceptionConfig.segmenter``). Printed packaging cut the colour-edge
segmentation of ``oversegment`` into ~13 patches per object on the OSD learn frames; here colour
never cuts a patch (it stays a pair feature). Three steps:

1. *Region growing on normals and depth continuity.* Normals from a wider box filter than the
   colour segmentation uses (Kinect v1 noise at ~1 m scatters 2-pixel normals by ~20 degrees),
   creases where normals 3 px apart differ by ``surface_crease_deg``, dilated by one pixel so the
   noisy crease lines close; connected components of the rest, fragments absorbed by the nearest
   patch pixel that is close in 3D (``oversegment`` without its colour test).
2. *Model fitting and selection.* Adjacent patches (depth-continuous shared boundary) are merged
   greedily, best fit first, while their union is explained by one smooth surface: a plane or a
   quadric height field h(u, v) = a u^2 + b uv + c v^2 + d u + e v + f over the union's principal
   plane (cylinders, bottles and slightly bent faces), chosen by BIC,
   BIC = N log(RSS / N) + k log N with k = 3 (plane) or 6 (quadric). A merge needs the chosen
   model's RMS residual within the sensor's noise, ``surface_fit_abs + surface_fit_rel * z^2``,
   and the normals on both sides of the shared boundary within ``surface_merge_deg``: a box edge
   is also close to a quadric, but its two faces meet at a crease.
3. *Leftover pixels.* Support pixels still in no patch (shadows of the crease lines, thin slivers)
   join the nearest patch within ``surface_fill_px`` pixels when that close in 3D.
"""

from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from objcomp_replay.perception import geometry, oversegment
from objcomp_replay.perception.config import PerceptionConfig

#: points per patch used for model fitting (evenly spaced, deterministic): the fit's RMS settles
#: to ~0.1 mm well below this, while fitting all pixels of a 20k-pixel face costs ~1 ms per try
FIT_POINTS = 600


def surface_normals(points_cam: np.ndarray, valid: np.ndarray, jump: np.ndarray,
                    cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray]:
    """Normals on the surface segmenter's wider stencil (see module notes)."""
    wide = cfg.surface_normal_config()
    return geometry.smoothed_normals(points_cam, valid, jump, wide)


def surface_edges(normals: np.ndarray, has_normal: np.ndarray, jump: np.ndarray,
                  cfg: PerceptionConfig) -> np.ndarray:
    """Depth jumps plus creases of the wide normals, the creases dilated by one pixel."""
    crease = geometry.crease_pixels(normals, has_normal, cfg.surface_normal_config())
    crease = cv2.dilate(crease.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    return jump | crease


def _adjacency(labels: np.ndarray, depth: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """(n, n) int64 counts of depth-continuous 4-neighbour label changes (symmetric)."""
    n = int(labels.max()) + 1
    thr = geometry.jump_threshold(depth, cfg)
    cnt = np.zeros((n, n), np.int64)
    for a, b in (((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
                 ((slice(1, None), slice(None)), (slice(None, -1), slice(None)))):
        la, lb = labels[a], labels[b]
        ok = (la >= 0) & (lb >= 0) & (la != lb)
        ok &= np.abs(depth[a] - depth[b]) <= np.minimum(thr[a], thr[b])
        np.add.at(cnt, (la[ok], lb[ok]), 1)
    return cnt + cnt.T


def _fit(points: np.ndarray) -> tuple[float, np.ndarray]:
    """(RMS residual of the BIC-selected plane or quadric, unit normal of the principal plane)."""
    c = points - points.mean(axis=0)
    _, vec = np.linalg.eigh(c.T @ c)
    normal, u_ax, v_ax = vec[:, 0], vec[:, 2], vec[:, 1]
    h, u, v = c @ normal, c @ u_ax, c @ v_ax
    N = len(h)
    rss_plane = float(h @ h)
    A = np.column_stack([u * u, u * v, v * v, u, v, np.ones(N)])
    coef, *_ = np.linalg.lstsq(A, h, rcond=None)
    rss_quad = float(np.sum((A @ coef - h) ** 2))
    bic = [N * np.log(max(r, 1e-18) / N) + k * np.log(N) for r, k in ((rss_plane, 3), (rss_quad, 6))]
    rss = rss_plane if bic[0] <= bic[1] else rss_quad
    return float(np.sqrt(rss / N)), normal


def _subsample(idx: np.ndarray, k: int) -> np.ndarray:
    if len(idx) <= k:
        return idx
    return idx[np.linspace(0, len(idx) - 1, k).round().astype(np.int64)]


def _boundary_normal_cos(labels: np.ndarray, normals: np.ndarray, has_normal: np.ndarray,
                         i: int, j: int, pix: np.ndarray, band_px: int = 3) -> float:
    """Cosine between the mean normals of patch i and of patch j within ``band_px`` pixels of
    their shared boundary (computed in the pair's bounding box ``pix``: flat indices of both);
    1 when either side has no normal there."""
    w = labels.shape[1]
    r, c = pix // w, pix % w
    box = (slice(max(r.min() - 1, 0), r.max() + 2), slice(max(c.min() - 1, 0), c.max() + 2))
    lab = labels[box]
    k = np.ones((2 * band_px + 1, 2 * band_px + 1), np.uint8)
    near_i = cv2.dilate((lab == i).astype(np.uint8), k) > 0
    near_j = cv2.dilate((lab == j).astype(np.uint8), k) > 0
    hn = has_normal[box]
    sel_i = near_j & (lab == i) & hn
    sel_j = near_i & (lab == j) & hn
    if not sel_i.any() or not sel_j.any():
        return 1.0
    nb = normals[box]
    ni, nj = nb[sel_i].sum(axis=0), nb[sel_j].sum(axis=0)
    return float(ni @ nj / max(np.linalg.norm(ni) * np.linalg.norm(nj), 1e-12))


def merge_by_surface_model(labels: np.ndarray, points_cam: np.ndarray, depth: np.ndarray,
                           normals: np.ndarray, has_normal: np.ndarray,
                           cfg: PerceptionConfig,
                           image_shape: tuple[int, int] | None = None) -> np.ndarray:
    """Greedy best-first merging of adjacent patches whose union one smooth surface explains
    (``image_shape``: the full image's (H, W) when the arrays are a crop of it)."""
    n = int(labels.max()) + 1
    if n < 2:
        return labels
    flat = labels.ravel()
    pix = np.flatnonzero(flat >= 0)
    order = pix[np.argsort(flat[pix], kind="stable")]
    starts = np.r_[0, np.cumsum(np.bincount(flat[pix], minlength=n))]
    members: dict[int, np.ndarray] = {i: order[starts[i]:starts[i + 1]] for i in range(n)}
    P = points_cam.reshape(-1, 3).astype(np.float64)
    adj = _adjacency(labels, depth, cfg)
    min_touch = cfg.scaled_px(cfg.min_touch_px, *(image_shape or labels.shape))
    cos_merge = np.cos(np.deg2rad(cfg.surface_merge_deg))
    parent = np.arange(n)
    cur = labels.copy()
    tried: dict[tuple[int, int], float] = {}
    while True:
        best, best_pair = np.inf, None
        ii, jj = np.nonzero(np.triu(adj >= min_touch, 1))
        for i, j in zip(ii.tolist(), jj.tolist()):
            key = (i, j)
            if key not in tried:
                idx = np.concatenate([_subsample(members[i], FIT_POINTS // 2),
                                      _subsample(members[j], FIT_POINTS // 2)])
                pts = P[idx]
                rms, _ = _fit(pts)
                z = float(pts[:, 2].mean())
                score = rms / (cfg.surface_fit_abs + cfg.surface_fit_rel * z * z)
                if score <= 1.0:
                    both = np.concatenate([members[i], members[j]])
                    if _boundary_normal_cos(cur, normals, has_normal, i, j, both) < cos_merge:
                        score = np.inf
                tried[key] = score
            if tried[key] < best:
                best, best_pair = tried[key], key
        if best_pair is None or best > 1.0:
            break
        i, j = best_pair  # j joins i
        members[i] = np.sort(np.concatenate([members[i], members.pop(j)]))
        cur.ravel()[members[i]] = i
        parent[parent == j] = i
        adj[i] += adj[j]
        adj[:, i] += adj[:, j]
        adj[j] = 0
        adj[:, j] = 0
        adj[i, i] = 0
        tried = {k: v for k, v in tried.items() if i not in k and j not in k}
    return cur


def fill_leftovers(labels: np.ndarray, points_cam: np.ndarray, support: np.ndarray,
                   cfg: PerceptionConfig) -> np.ndarray:
    """Support pixels in no patch join the nearest patch pixel within reach in image and 3D."""
    free = support & (labels < 0)
    if not free.any() or not (labels >= 0).any():
        return labels
    dist, (iy, ix) = ndimage.distance_transform_edt(labels < 0, return_indices=True)
    fy, fx = np.nonzero(free & (dist <= cfg.surface_fill_px))
    ny, nx = iy[fy, fx], ix[fy, fx]
    d3 = np.linalg.norm(points_cam[fy, fx] - points_cam[ny, nx], axis=1)
    ok = d3 <= cfg.grow_dist + 0.004 * dist[fy, fx]
    out = labels.copy()
    out[fy[ok], fx[ok]] = labels[ny[ok], nx[ok]]
    return out


def _support_box(support: np.ndarray, margin: int) -> tuple[slice, slice] | None:
    """Bounding box of the support pixels grown by ``margin`` (None when there are none)."""
    rows = np.flatnonzero(support.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(support.any(axis=0))
    h, w = support.shape
    return (slice(max(rows[0] - margin, 0), min(rows[-1] + margin + 1, h)),
            slice(max(cols[0] - margin, 0), min(cols[-1] + margin + 1, w)))


def surface_patches(points_cam: np.ndarray, depth: np.ndarray, valid: np.ndarray,
                    support: np.ndarray, jump: np.ndarray,
                    cfg: PerceptionConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(labels (H, W) int32 numbered in raster order, -1 outside; wide normals; has_normal).

    All work happens in the support's bounding box grown by the normal and crease stencils
    (objects cover a fifth of a 640x480 OSD frame): every stencil reaching a support pixel lies
    inside it, so the result equals the full-image computation; normals outside are zero.
    """
    h, w = support.shape
    labels = np.full((h, w), -1, np.int32)
    normals = np.zeros((h, w, 3), np.float32)
    has_normal = np.zeros((h, w), bool)
    margin = (cfg.surface_smooth_px + 2 * cfg.surface_normal_step_px
              + 2 * cfg.surface_crease_step_px + 4)
    box = _support_box(support, margin)
    if box is None:
        return labels, normals, has_normal
    pts, dep, val, sup, jmp = (a[box] for a in (points_cam, depth, valid, support, jump))
    n_box, hn_box = surface_normals(pts, val, jmp, cfg)
    edges = surface_edges(n_box, hn_box, jmp, cfg)
    lab = oversegment.oversegment(pts, sup, edges, None, cfg, (h, w))
    lab = merge_by_surface_model(lab, pts, dep, n_box, hn_box, cfg, (h, w))
    lab = fill_leftovers(lab, pts, sup, cfg)
    labels[box] = lab
    normals[box] = n_box
    has_normal[box] = hn_box
    return oversegment.renumber(labels), normals, has_normal
