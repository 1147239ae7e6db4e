"""Every tunable number of perception in one frozen dataclass.

The thresholds trade over- against under-segmentation; the docs/method-notes.md ask for over-segmentation
(an under-segmented patch can never be split by the belief), so the defaults cut eagerly and let
the pair model join patches again. Keeping them in one place makes a replay with other perception
settings a one-argument change and records exactly what produced a percept.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

from objcomp_replay.types import Workspace

#: Where the shipped pair model lives (a data folder beside the package, never imported as code).
DEFAULT_PAIR_MODEL = Path(__file__).resolve().parents[2] / "datasets" / "models" / "pair_model.json"
#: the pair model of surface patches, trained on the real OSD learn frames (datasets/models)
DEFAULT_REAL_PAIR_MODEL = DEFAULT_PAIR_MODEL.with_name("pair_model_real.json")

if TYPE_CHECKING:
    from objcomp_replay.perception.segmenters import Segmenter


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
    # --- surface patches (perception/surfaces.py) ------------------------------------------
    # "colour": the edge segmentation above (depth jumps, creases and colour edges), "surface":
    # surface patches, "auto": surface patches on frames without a camera pose (real frames,
    # where the table is estimated), colour edges on simulated frames. Why auto: on the 45 OSD
    # learn frames the colour segmentation made 12.8 patches per object (surface: see
    # datasets/models/README.md); on simulated toy bricks, whose composites are told apart by
    # colour alone, the colour edges are what keeps patches pure
    segmenter: str = "auto"
    surface_smooth_px: int = 5  # wider normal stencil than the colour segmentation (Kinect noise)
    surface_normal_step_px: int = 3
    surface_crease_step_px: int = 3
    surface_crease_deg: float = 25.0
    surface_fit_abs: float = 0.002  # RMS residual a surface model may leave: abs + rel * z^2 (m);
    surface_fit_rel: float = 0.002  # Kinect v1 depth noise is ~1.5 mm at 1 m, 6 mm at 2 m
    surface_merge_deg: float = 40.0  # normals on both sides of a merged boundary at most this apart
    # (OSD learn frames: 20 deg 3.9 patches per object, 30: 3.3, 40: 3.1, 50: 3.0; purity 0.99 throughout)
    surface_fill_px: int = 8  # leftover support pixels join a patch at most this far away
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
    pair_model_path: Path = DEFAULT_PAIR_MODEL  # scores colour-edge patches (simulated episodes)
    # scores surface patches (real frames): features of surface patches differ in distribution
    # from colour-edge patches, so each segmenter has the model trained on its own patches
    surface_pair_model_path: Path = DEFAULT_REAL_PAIR_MODEL

    def surface_normal_config(self) -> PerceptionConfig:
        """These settings with the surface segmenter's normal stencil and crease angle."""
        return replace(self, smooth_px=self.surface_smooth_px,
                       normal_step_px=self.surface_normal_step_px,
                       crease_step_px=self.surface_crease_step_px,
                       crease_deg=self.surface_crease_deg)

    def uses_surfaces(self, has_pose: bool) -> bool:
        """Whether a frame (with or without a known camera pose) gets surface patches."""
        return self.segmenter_for(has_pose).name == "surface"

    def segmenter_for(self, has_pose: bool, has_masks: bool = False) -> Segmenter:
        """The segmenter a frame gets (``perception.segmenters.resolve``; InputError for an
        unknown name)."""
        from objcomp_replay.perception.segmenters import resolve

        return resolve(self.segmenter, has_pose=has_pose, has_masks=has_masks)

    def pair_model_for(self, has_pose: bool, has_masks: bool = False) -> Path:
        """The pair model file scoring the patches a frame gets (see ``segmenter_for``)."""
        return Path(self.segmenter_for(has_pose, has_masks).pair_model(self, has_pose))

    def scaled_px(self, value: int, height: int, width: int) -> int:
        """A pixel-count setting scaled from 640x480 to the actual image area (at least 1)."""
        return max(1, int(round(value * (height * width) / (640 * 480))))
