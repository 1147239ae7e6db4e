"""Every tunable number of perception in one frozen dataclass.

The thresholds trade over- against under-segmentation; the method notes ask for over-segmentation
(an under-segmented patch can never be split by the belief), so the defaults cut eagerly and let
the pair model join patches again. Keeping them in one place makes a replay with other perception
settings a one-argument change and records exactly what produced a percept.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from objcomp_replay.types import Workspace

#: Where the shipped pair model lives (a data folder beside the package, never imported as code).
DEFAULT_PAIR_MODEL = Path(__file__).resolve().parents[2] / "datasets" / "models" / "pair_model.json"


@dataclass(frozen=True)
class PerceptionConfig:
    """Settings of :func:`objcomp_replay.perception.perceive`.

    Lengths are metres, angles degrees, pixel counts refer to a 640x480 image and scale with the
    image area so the same settings serve other resolutions.
    """

    # --- validity and support -------------------------------------------------------------
    min_depth: float = 0.1  # closer readings are sensor artefacts (Kinect min range ~0.5 m)
    max_depth: float = 4.0
    min_height: float = 0.003  # points closer to the table than min_height + min_height_rel * z^2
    min_height_rel: float = 0.003  # belong to it (the table's own depth noise grows with range z)
    workspace: Workspace = field(default_factory=Workspace)  # used when the camera pose is given
    # --- table plane (frames without a pose) ------------------------------------------------
    plane_distance: float = 0.012  # RANSAC inlier distance; Kinect noise at 1.3 m is ~5 mm
    plane_iterations: int = 500
    plane_min_inlier_share: float = 0.15  # of the valid points; below that there is no table
    plane_seed: int = 0  # open3d RANSAC seed, for bit-identical repeated runs
    real_workspace_margin: float = 0.05  # grown around the table inliers' extent
    real_z_max: float = 0.4  # objects higher than this above the table are not on it
    # --- oversegmentation -----------------------------------------------------------------
    smooth_px: int = 3  # box window on the point map before normals (noise vs. crease blur)
    normal_step_px: int = 2  # half-baseline of the central differences giving normals
    crease_step_px: int = 2  # normals this far apart are compared to find creases
    crease_deg: float = 20.0  # angle between those normals marking a crease
    jump_abs: float = 0.004  # depth jump threshold = jump_abs + jump_rel * z^2 (Kinect-like)
    jump_rel: float = 0.008
    colour_blur_sigma: float = 1.0
    colour_edge: float = 14.0  # CIELAB delta E across two pixels that marks a colour edge
    min_patch_px: int = 20  # smaller seed regions are fragments, absorbed or dropped
    grow_px: int = 4  # how far fragments and edge pixels are absorbed into patches
    grow_dist: float = 0.008  # ... and only when that close in 3D to the patch pixel they join
    grow_colour: float = 30.0  # ... and that close in colour (CIELAB delta E, unblurred)
    # --- neighbourhood and candidates --------------------------------------------------------
    gap_px: int = 4  # look across this many unlabelled, non-table pixels for the neighbour
    min_touch_px: int = 4  # shared depth-continuous boundary needed to "touch in 3D"
    min_occluder_px: int = 4  # shared boundary with a nearer patch to count it as an occluder
    max_occluded_gap: float = 0.35  # farthest centroids joined behind an occluder
    # the paper's "if they occlude each other": an occluder and the patch it occludes may be one
    # object (perception/candidates.py; off reproduces the graph before issue 11)
    occluder_occluded_candidates: bool = True
    # --- patch attributes and pair model -------------------------------------------------
    max_points: int = 400  # per patch, for grasp planning
    eps: float = 1e-3  # pair probabilities are clipped to [eps, 1 - eps]
    pair_model_path: Path = DEFAULT_PAIR_MODEL

    def scaled_px(self, value: int, height: int, width: int) -> int:
        """A pixel-count setting scaled from 640x480 to the actual image area (at least 1)."""
        return max(1, int(round(value * (height * width) / (640 * 480))))
