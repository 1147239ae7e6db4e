"""Parameters of belief estimation, as explicit dataclasses so a recording can store and replay them.

Every choice the paper leaves open (tolerances, voxel size, how random CFTP starts are drawn) is a
named field here rather than a constant buried in the code, so a replay can vary it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any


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
    # tau: Algorithm 1's D sums tau * log(P(c=0)/P(c=1)) over U x V, i.e. the belief's
    # compositions follow prod_ij P(c_ij)^tau. The pair probabilities are calibrated one pair at
    # a time, but the product multiplies every in-group pair of two components as if each were
    # independent evidence; pairs of the same two surfaces are not, so the product counts their
    # evidence several times (composite likelihood) and the belief ends more certain than its
    # input. tau < 1 is the usual magnitude correction of a composite likelihood. 1.0 (the paper,
    # every simulated episode and every recording made before the field existed) leaves the
    # chain bit for bit as before; real frames scored by the real-frame pair model use
    # REAL_FRAME_PAIR_LOGIT_SCALE (below), chosen by cross-validation on the OSD learn split
    pair_logit_scale: float = 1.0


#: ``pair_logit_scale`` where the real-frame pair model scores the patches (frames without a
#: camera pose, ``datasets/models/pair_model_real.json``). Chosen by
#: ``benchmarks/belief_calibration.py`` on the 45 OSD learn frames only (out-of-fold pair
#: models, 5 folds by frame), the tau nearest 1 within one frame-level standard error of the
#: lowest pooled belief Brier: tau 0.5 / 0.8 / 1.0 / 1.2 / 2.0 -> 0.0327 / 0.0310 / 0.0307 /
#: 0.0304 / 0.0301 (SE of 2.0 vs 1.0: 0.0007), the pair model 0.0364. Tempering does not help
#: (the model card, datasets/models/README.md, says why), so real frames keep the paper's chain
REAL_FRAME_PAIR_LOGIT_SCALE = 1.0


def real_frame_params(params: MCMCParams | None = None) -> MCMCParams:
    """``params`` (default: the paper's) with the real-frame pair log-odds scale."""
    return replace(params or MCMCParams(), pair_logit_scale=REAL_FRAME_PAIR_LOGIT_SCALE)


def real_frame_mcmc(mcmc: Mapping[str, Any] | None, has_pose: bool,
                    pair_model: object | None = None) -> dict[str, Any]:
    """An imported session's MCMC overrides: the real-frame pair log-odds scale where the shipped
    real-frame pair model scores the frames (no camera pose, no ``--pair-model``), unless the
    user's ``mcmc`` sets one; otherwise ``mcmc`` as given."""
    chosen = dict(mcmc or {})
    if has_pose or pair_model is not None:
        return chosen
    return {"pair_logit_scale": REAL_FRAME_PAIR_LOGIT_SCALE, **chosen}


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
