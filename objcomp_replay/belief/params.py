"""Parameters of belief estimation, as explicit dataclasses so a recording can store and replay them.

Every choice the paper leaves open (tolerances, voxel size, how random CFTP starts are drawn) is a
named field here rather than a constant buried in the code, so a replay can vary it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MCMCParams:
    """Algorithms 1-3. Defaults are the paper's (|H| = 2000, N_ESS = 200, N_start = 100, T_max = 131072)."""

    n_samples: int = 2000  # |H|: samples kept after even pruning
    n_ess: int = 200  # N_ESS: stop doubling once the minimum ESS over direct connections reaches it
    n_start: int = 100  # N_start: CFTP start states (all on, all off, and N_start - 2 random)
    t_max: int = 131072  # T_max: hard limit on the horizon of CFTP and of the sampling chain
    factorise_groups: bool = True  # sample each independent group on its own (same distribution)
    random_start_p_on: float = 0.5  # P(delta = 1) of each connection in a random CFTP start state
    dedup_every: int = 16  # CFTP merges identical chains every this many steps (speed only)


@dataclass(frozen=True)
class HistoryParams:
    """How the grasp history is matched to the current patches (paper eq. 1-2)."""

    same_grasp_distance: float = 0.01  # m: two grasps closer than this (and same yaw) are one grasp
    same_grasp_yaw: float = 0.1  # rad, modulo pi (a parallel-jaw grasp is symmetric)
    moved_point_distance: float = 0.01  # m: a patch point this close to a moved point "moved"
    moved_patch_share: float = 0.5  # a patch moved when more than this share of its points moved
    allow_split_moved: bool = False  # True: the moved patches may form several objects (multi-lifts)


@dataclass(frozen=True)
class HallucinationParams:
    """Hidden-object hallucination (paper section 4.4)."""

    voxel_size: float = 0.01  # m: patch points are voxelised at this size before casting rays
    p_red_low: float = 0.2  # the average visible redness is scaled into [p_red_low, p_red_high]
    p_red_high: float = 0.8
    min_visible_fraction: float = 0.05  # V_visible is kept >= this share of V_total (no division by 0)
