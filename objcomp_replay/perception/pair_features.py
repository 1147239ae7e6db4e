"""Pair features in the spirit of Richtsfeld et al. 2014, for every patch pair inside a group.

The pair model must score pairs that do not touch (joined only through others or behind an
occluder) as well as neighbours, so the features mix boundary evidence (zero when there is no
shared boundary, flagged by ``touching``) with whole-patch relations (colour, orientation,
coplanarity, size, distance, support by the table). All features are computed for all pairs at
once from the patch table and the boundary counts. Lengths are divided by patch sizes so the
features mean the same for 3 cm toy bricks (training) and 30 cm cereal boxes (OSD): absolute
distances were the strongest feature in simulation and transferred worst to real frames.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path

from objcomp_replay.perception.boundaries import BoundaryStats
from objcomp_replay.perception.patches import PatchTable

#: a patch whose lowest point is below this (m) reaches down to the table
ON_TABLE = 0.02

#: every feature this module can compute, with what it measures
FEATURE_DOCS: dict[str, str] = {
    "colour_delta_e": "CIELAB distance of mean colours",
    "lightness_diff": "|dL|: shading differs between faces of one object",
    "chroma_diff": "distance in the a-b plane: hue/saturation change",
    "texture_max": "larger of the two colour spreads (textured surfaces)",
    "red_diff": "|p_red_i - p_red_j|",
    "normal_cos": "cosine of the angle between mean normals",
    "planarity_min": "curved patches have short mean normals",
    "touching": "depth-continuous shared boundary exists",
    "boundary_share": "continuous shared boundary / shorter patch boundary",
    "boundary_px_log": "log(1 + continuous shared boundary pixels)",
    "boundary_depth_gap": "mean |dz| / jump threshold along the continuous shared boundary",
    "occluder_flag": "candidate only because a nearer patch lies between them",
    "occlusion_border": "shared boundary where one is in front of the other / shorter boundary",
    "convexity": "(n_i - n_j) . (c_i - c_j) / |c_i - c_j|: > 0 convex, < 0 concave",
    "coplanarity": "mean distance of each centroid from the other's plane (m)",
    "coplanarity_rel": "coplanarity / (size_i + size_j), size = sqrt(area)",
    "size_ratio": "smaller / larger visible area",
    "log_area_min": "log of the smaller visible area (m^2)",
    "centroid_dist": "centroid distance (m)",
    "centroid_dist_rel": "centroid distance / (size_i + size_j)",
    "aabb_gap": "gap between the world-aligned boxes (m), 0 when overlapping",
    "aabb_gap_rel": "aabb_gap / (size_i + size_j)",
    "zmin_max": "the higher of the two lowest points (m): both resting on the table?",
    "on_table": "how many of the two reach down to the table (lowest point < 2 cm)",
    "zmin_diff": "|difference of the lowest points| (m)",
    "zmin_diff_rel": "zmin_diff / larger z extent",
    "height_overlap": "overlap of the z ranges / shorter z range",
    "xy_overlap": "overlap of the xy boxes / smaller xy box",
    "graph_hops": "shortest path in the touching/common-occluder graph (1 = direct), capped at 6",
    "common_touching": "patches touching both (the faces around one brick's edge share them)",
}

#: the features the pair model uses, in column order (a model file records them and is checked)
FEATURE_NAMES: tuple[str, ...] = tuple(FEATURE_DOCS)



def pairs_in_groups(groups: np.ndarray) -> np.ndarray:
    """(p, 2) int64 pairs i < j with equal group, in lexicographic order."""
    same = groups[:, None] == groups[None, :]
    i, j = np.nonzero(np.triu(same, 1))
    return np.stack([i, j], axis=1).astype(np.int64).reshape(-1, 2)


def pair_features(pairs: np.ndarray, table: PatchTable, stats: BoundaryStats,
                  touching: np.ndarray, occluded: np.ndarray,
                  names: tuple[str, ...] = FEATURE_NAMES) -> np.ndarray:
    """(p, len(names)) float64 feature matrix, columns in the order of ``names``."""
    if len(pairs) == 0:
        return np.zeros((0, len(names)))
    i, j = pairs[:, 0], pairs[:, 1]
    lab_i, lab_j = table.mean_lab[i], table.mean_lab[j]
    delta = lab_i - lab_j
    ni, nj = table.normal[i], table.normal[j]
    ci, cj = table.centroid[i], table.centroid[j]
    dc = ci - cj
    dist = np.linalg.norm(dc, axis=1)
    perim = np.maximum(stats.boundary_pixels.sum(axis=1), 1).astype(np.float64)
    shorter = np.minimum(perim[i], perim[j])
    cont = (stats.continuous_pixels[i, j] + stats.continuous_pixels[j, i]).astype(np.float64)
    gap_sum = stats.depth_gap_sum[i, j] + stats.depth_gap_sum[j, i]
    occl = (stats.occluding_pixels[i, j] + stats.occluding_pixels[j, i]).astype(np.float64)
    area_i, area_j = table.area[i], table.area[j]
    gap = np.maximum(0.0, np.maximum(table.lo[i] - table.hi[j], table.lo[j] - table.hi[i]))
    zr_i = table.hi[i, 2] - table.lo[i, 2]
    zr_j = table.hi[j, 2] - table.lo[j, 2]
    z_ov = np.minimum(table.hi[i, 2], table.hi[j, 2]) - np.maximum(table.lo[i, 2], table.lo[j, 2])
    ov_xy = np.clip(np.minimum(table.hi[i, :2], table.hi[j, :2])
                    - np.maximum(table.lo[i, :2], table.lo[j, :2]), 0.0, None).prod(axis=1)
    box_i = (table.hi[i, :2] - table.lo[i, :2]).prod(axis=1)
    box_j = (table.hi[j, :2] - table.lo[j, :2]).prod(axis=1)
    safe = np.maximum(dist, 1e-6)
    size = np.sqrt(area_i) + np.sqrt(area_j) + 1e-6
    zr_max = np.maximum(np.maximum(zr_i, zr_j), 0.01)
    coplanarity = 0.5 * (np.abs((dc * nj).sum(axis=1)) + np.abs((dc * ni).sum(axis=1)))
    aabb_gap = np.linalg.norm(gap, axis=1)
    cand = touching | occluded
    hops = shortest_path(csr_matrix(cand.astype(np.float64)), unweighted=True,
                         directed=False, indices=np.unique(i))
    row = np.searchsorted(np.unique(i), i)
    t = touching.astype(np.int64)
    cols = {
        "colour_delta_e": np.linalg.norm(delta, axis=1),
        "lightness_diff": np.abs(delta[:, 0]),
        "chroma_diff": np.linalg.norm(delta[:, 1:], axis=1),
        "texture_max": np.maximum(table.lab_std[i], table.lab_std[j]),
        "red_diff": np.abs(table.p_red[i] - table.p_red[j]),
        "normal_cos": np.clip((ni * nj).sum(axis=1), -1.0, 1.0),
        "planarity_min": np.minimum(table.planarity[i], table.planarity[j]),
        "touching": touching[i, j].astype(np.float64),
        "boundary_share": cont / shorter,
        "boundary_px_log": np.log1p(cont),
        "boundary_depth_gap": np.where(cont > 0, gap_sum / np.maximum(cont, 1.0), 0.0),
        "occluder_flag": occluded[i, j].astype(np.float64),
        "occlusion_border": occl / shorter,
        "convexity": ((ni - nj) * dc).sum(axis=1) / safe,
        "coplanarity": coplanarity,
        "coplanarity_rel": coplanarity / size,
        "size_ratio": np.minimum(area_i, area_j) / np.maximum(np.maximum(area_i, area_j), 1e-12),
        "log_area_min": np.log(np.maximum(np.minimum(area_i, area_j), 1e-8)),
        "centroid_dist": dist,
        "centroid_dist_rel": dist / size,
        "aabb_gap": aabb_gap,
        "aabb_gap_rel": aabb_gap / size,
        "zmin_max": np.maximum(table.lo[i, 2], table.lo[j, 2]),
        "on_table": (table.lo[i, 2] < ON_TABLE).astype(np.float64) + (table.lo[j, 2] < ON_TABLE),
        "zmin_diff": np.abs(table.lo[i, 2] - table.lo[j, 2]),
        "zmin_diff_rel": np.abs(table.lo[i, 2] - table.lo[j, 2]) / zr_max,
        "height_overlap": z_ov / np.maximum(np.minimum(zr_i, zr_j), 1e-3),
        "xy_overlap": ov_xy / np.maximum(np.minimum(box_i, box_j), 1e-8),
        "graph_hops": np.minimum(hops[row, j], 6.0),
        "common_touching": (t[i] * t[j]).sum(axis=1).astype(np.float64),
    }
    f = np.column_stack([cols[name] for name in names])
    return f
