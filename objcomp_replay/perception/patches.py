"""Per-patch attributes from the label image: everything grasping and the observation model need.

All per-patch sums are ``np.bincount`` over the labelled pixels (one pass for all patches), the
only per-patch Python work is building the small Patch records.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from objcomp_replay.types import Patch


@dataclass
class PatchTable:
    """Column arrays of the patch attributes, used by the pair features before Patch objects exist."""

    n_pixels: np.ndarray  # (n,)
    centroid: np.ndarray  # (n, 3) world
    normal: np.ndarray  # (n, 3) world, unit
    planarity: np.ndarray  # (n,) length of the mean per-pixel normal (1 = flat)
    mean_rgb: np.ndarray  # (n, 3) in [0, 1]
    mean_lab: np.ndarray  # (n, 3)
    lab_std: np.ndarray  # (n,) colour spread (texture)
    p_red: np.ndarray  # (n,)
    area: np.ndarray  # (n,) m^2
    lo: np.ndarray  # (n, 3) world AABB
    hi: np.ndarray  # (n, 3)
    bbox: np.ndarray  # (n, 4) u0, v0, u1, v1 exclusive
    order: np.ndarray  # pixel indices sorted by label
    starts: np.ndarray  # (n + 1,) offsets of each patch's pixels in ``order``


def _sums(lab: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    return np.stack([np.bincount(lab, weights=values[:, k], minlength=n)
                     for k in range(values.shape[1])], axis=1)


def patch_table(labels: np.ndarray, n: int, points_world: np.ndarray, normals_world: np.ndarray,
                has_normal: np.ndarray, rgb: np.ndarray, lab_img: np.ndarray, red: np.ndarray,
                depth: np.ndarray, K: np.ndarray, ray_cos: np.ndarray) -> PatchTable:
    """Column attributes of ``n`` patches (world-frame geometry).

    ``ray_cos`` is cos(ray, normal) / cos(ray, optical axis) per pixel, the foreshortening that
    turns a pixel's z^2 / (fx fy) footprint into surface area (clipped so grazing pixels count
    at most 4x).
    """
    flat = labels.ravel()
    pix = np.flatnonzero(flat >= 0)
    lab = flat[pix].astype(np.int64)
    order = pix[np.argsort(lab, kind="stable")]
    counts = np.bincount(lab, minlength=n)
    starts = np.r_[0, np.cumsum(counts)]
    cnt = np.maximum(counts, 1)[:, None].astype(np.float64)
    P = points_world.reshape(-1, 3)[pix]
    centroid = _sums(lab, P, n) / cnt
    hn = has_normal.ravel()[pix]
    N = normals_world.reshape(-1, 3)[pix] * hn[:, None]
    nsum = _sums(lab, N, n)
    ncount = np.maximum(np.bincount(lab, weights=hn.astype(np.float64), minlength=n), 1.0)
    mean_n = nsum / ncount[:, None]
    planarity = np.linalg.norm(mean_n, axis=1)
    normal = np.where(planarity[:, None] > 1e-9, mean_n / np.maximum(planarity, 1e-9)[:, None],
                      np.array([0.0, 0.0, 1.0]))
    C = rgb.reshape(-1, 3)[pix].astype(np.float64) / 255.0
    mean_rgb = _sums(lab, C, n) / cnt
    L = lab_img.reshape(-1, 3)[pix].astype(np.float64)
    mean_lab = _sums(lab, L, n) / cnt
    sq = _sums(lab, L * L, n) / cnt
    lab_std = np.sqrt(np.maximum(sq - mean_lab ** 2, 0.0).sum(axis=1))
    p_red = np.bincount(lab, weights=red.ravel()[pix].astype(np.float64), minlength=n) / cnt[:, 0]
    z = depth.ravel()[pix].astype(np.float64)
    pix_area = z * z / (K[0, 0] * K[1, 1]) / np.maximum(ray_cos.ravel()[pix], 0.25)
    area = np.bincount(lab, weights=pix_area, minlength=n)
    lo = np.full((n, 3), np.inf)
    hi = np.full((n, 3), -np.inf)
    for k in range(3):
        np.minimum.at(lo[:, k], lab, P[:, k])
        np.maximum.at(hi[:, k], lab, P[:, k])
    h, w = labels.shape
    vv, uu = pix // w, pix % w
    bbox = np.zeros((n, 4), np.int64)
    bbox[:, 0], bbox[:, 1] = w, h
    np.minimum.at(bbox[:, 0], lab, uu)
    np.minimum.at(bbox[:, 1], lab, vv)
    np.maximum.at(bbox[:, 2], lab, uu + 1)
    np.maximum.at(bbox[:, 3], lab, vv + 1)
    return PatchTable(counts, centroid, normal, planarity, mean_rgb, mean_lab, lab_std, p_red,
                      area, lo, hi, bbox, order, starts)


def build_patches(table: PatchTable, points_world: np.ndarray, occlusion: np.ndarray,
                  groups: np.ndarray, max_points: int) -> list[Patch]:
    """Patch records; points are an evenly spaced (deterministic) subsample of the patch pixels."""
    P = points_world.reshape(-1, 3)
    out = []
    for i in range(len(table.n_pixels)):
        idx = table.order[table.starts[i]:table.starts[i + 1]]
        if len(idx) > max_points:
            idx = idx[np.linspace(0, len(idx) - 1, max_points).round().astype(np.int64)]
        out.append(Patch(
            index=i, n_pixels=int(table.n_pixels[i]), points=P[idx].astype(np.float64),
            centroid=table.centroid[i].copy(), normal=table.normal[i].copy(),
            mean_rgb=table.mean_rgb[i].copy(), p_red=float(table.p_red[i]),
            area_m2=float(table.area[i]), occlusion=float(occlusion[i]),
            bbox=tuple(int(b) for b in table.bbox[i]), group=int(groups[i])))
    return out
