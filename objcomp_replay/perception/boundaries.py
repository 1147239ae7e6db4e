"""Who borders whom on the image, how long the shared boundary is, and who is in front.

For every boundary pixel of a patch and each of its four directions the *neighbour* is the first
pixel (within ``gap_px``) that is labelled or is plain table/background; thin unlabelled slivers
(dropped fragments, mixed pixels at depth edges) are looked across so an occluder separated by a
one-pixel seam of flying pixels still counts as bordering. Counting is per (pixel, neighbour label)
so a pixel touching patch j from two sides counts once for j.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from objcomp_replay.perception.config import PerceptionConfig
from objcomp_replay.perception.geometry import jump_threshold

_DIRS = ((0, 1), (0, -1), (1, 0), (-1, 0))


@dataclass
class BoundaryStats:
    """Per-pair boundary counts; column n is "no patch" (background, table, image border)."""

    boundary_pixels: np.ndarray  # (n, n + 1) int64
    occluding_pixels: np.ndarray  # (n, n + 1) int64: neighbour nearer by more than a depth jump
    continuous_pixels: np.ndarray  # (n, n + 1) int64: neighbour within the depth-jump threshold
    depth_gap_sum: np.ndarray  # (n, n + 1) float64: sum of |dz| / jump threshold over those


def _shifted(a: np.ndarray, dy: int, dx: int, fill) -> np.ndarray:
    """a[y + dy, x + dx] with ``fill`` outside the image."""
    out = np.full_like(a, fill)
    h, w = a.shape[:2]
    ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
    xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
    out[ys, xs] = a[yd, xd]
    return out


def boundary_stats(labels: np.ndarray, depth: np.ndarray, see_through: np.ndarray,
                   n: int, cfg: PerceptionConfig) -> BoundaryStats:
    """Count boundary relations of ``n`` patches.

    ``see_through`` marks unlabelled pixels that may be looked across (not table, not invalid
    background); ``depth`` is metres with 0 for invalid.
    """
    shape = (n, n + 1)
    if n == 0:
        z = np.zeros((0, 1), np.int64)
        return BoundaryStats(z, z.copy(), z.copy(), np.zeros((0, 1)))
    h, w = labels.shape
    pix = np.arange(h * w, dtype=np.int64).reshape(h, w)
    thr = jump_threshold(depth, cfg)
    own_all, nb_all, pix_all, near_all, cont_all, gap_all = [], [], [], [], [], []
    for dy, dx in _DIRS:
        nb = _shifted(labels, dy, dx, -2)  # -2: outside the image
        nz = _shifted(depth, dy, dx, 0.0)
        open_ = _shifted(see_through, dy, dx, False)  # every pixel passed so far is see-through
        for k in range(2, int(cfg.gap_px) + 1):
            through = (nb == -1) & open_
            if not through.any():
                break
            open_ &= _shifted(see_through, dy * k, dx * k, False)
            nb_k = _shifted(labels, dy * k, dx * k, -2)
            nz_k = _shifted(depth, dy * k, dx * k, 0.0)
            take = through & (nb_k != -1)
            nb = np.where(take, nb_k, nb)
            nz = np.where(take, nz_k, nz)
        sel = (labels >= 0) & (nb != labels)
        own = labels[sel]
        other = nb[sel]
        z0 = depth[sel]
        z1 = nz[sel]
        t = thr[sel]
        has = z1 > 0
        near = has & (z1 < z0 - t)
        cont = has & (np.abs(z1 - z0) <= t)
        other = np.where(other < 0, n, other)
        own_all.append(own)
        nb_all.append(other)
        pix_all.append(pix[sel])
        near_all.append(near)
        cont_all.append(cont)
        gap_all.append(np.where(cont, np.abs(z1 - z0) / t, 0.0))  # scale-free
    own = np.concatenate(own_all).astype(np.int64)
    other = np.concatenate(nb_all).astype(np.int64)
    pixel = np.concatenate(pix_all)
    near = np.concatenate(near_all)
    cont = np.concatenate(cont_all)
    gap = np.concatenate(gap_all).astype(np.float64)
    key = pixel * (n + 1) + other
    order = np.argsort(key, kind="stable")
    key, own, other = key[order], own[order], other[order]
    near, cont, gap = near[order], cont[order], gap[order]
    start = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    u_own, u_other = own[start], other[start]
    u_near = np.maximum.reduceat(near.astype(np.int8), start).astype(bool)
    u_cont = np.maximum.reduceat(cont.astype(np.int8), start).astype(bool) & ~u_near
    u_gap = np.minimum.reduceat(np.where(cont, gap, np.inf), start)
    u_gap = np.where(u_cont, u_gap, 0.0)
    cell = u_own * (n + 1) + u_other
    size = n * (n + 1)
    bp = np.bincount(cell, minlength=size).reshape(shape)
    op = np.bincount(cell, weights=u_near, minlength=size).astype(np.int64).reshape(shape)
    cp = np.bincount(cell, weights=u_cont, minlength=size).astype(np.int64).reshape(shape)
    gs = np.bincount(cell, weights=u_gap, minlength=size).reshape(shape)
    return BoundaryStats(bp.astype(np.int64), op, cp, gs)


def occlusion_fraction(stats: BoundaryStats) -> np.ndarray:
    """Per patch: share of its boundary bordering a nearer surface (0 without a boundary)."""
    tot = stats.boundary_pixels.sum(axis=1)
    occ = stats.occluding_pixels.sum(axis=1)
    return np.where(tot > 0, occ / np.maximum(tot, 1), 0.0)


def set_occlusion(boundary_pixels: np.ndarray, occluding_pixels: np.ndarray,
                  members: np.ndarray | list[int] | tuple[int, ...]) -> float:
    """Occlusion of a patch set (an object hypothesis) from a percept's boundary counts.

    The boundary of the set is what its patches share with patches outside it or with no patch;
    boundaries between members are interior. For one patch this equals ``Patch.occlusion``.
    """
    n = boundary_pixels.shape[0]
    idx = np.asarray(members, dtype=np.int64)
    outside = np.ones(n + 1, bool)
    outside[idx] = False
    tot = boundary_pixels[idx][:, outside].sum()
    occ = occluding_pixels[idx][:, outside].sum()
    return float(occ / tot) if tot > 0 else 0.0
