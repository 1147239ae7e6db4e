"""Trials of the planner's top-down PCA grasp with the simulated gripper, on true visible points.

Evaluation code (it reads the simulator's hidden truth, ``Frame.gt_body``): ``ground_truth_grasp``
is the planner's grasp on one body's true points, ``planner_grasp_trials`` executes it scene by
scene.

Measures whether the grasp the planner would compute for an object (``top_down_grasp``) lifts it
when the physics executes it, and whether the planner's blocking rule (``grasp_feasible``)
predicts the failures. Used by ``benchmarks/planning_bench.py`` and its test; not by the planner.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.pixels import backproject
from objcomp_replay.planning.manipulation.grasps import top_down_grasp
from objcomp_replay.types import Frame

MIN_VISIBLE_PIXELS = 30  # a body (nearly) hidden below this many pixels is skipped: no percept would hold it


def visible_points(frame: Frame, mask: np.ndarray) -> np.ndarray:
    """(k, 3) world points of the masked pixels with a depth reading (``pixels.backproject``
    through the frame's camera pose)."""
    if frame.T_world_camera is None:
        raise InputError("visible_points needs a frame with a camera pose")
    sel = mask & (frame.depth > 0)
    v, u = np.nonzero(sel)
    cam = backproject(u, v, frame.depth[sel].astype(np.float64), frame.K)
    T = frame.T_world_camera
    return cam @ T[:3, :3].T + T[:3, 3]


def ground_truth_grasp(frame: Frame, body: int) -> tuple[np.ndarray, float, float]:
    """The planner's top-down PCA grasp (``planning.manipulation.grasps.top_down_grasp``, the one
    implementation) computed on one body's true visible points.

    Returns (position, yaw, opening) as the planner's Grasp holds them (world frame, z up; yaw of
    the closing direction; opening between the contacts). Used to test the gripper on isolated
    objects and in demos; not by the planner.
    """
    if frame.gt_body is None or frame.T_world_camera is None:
        raise InputError("ground_truth_grasp needs a simulated frame with ground truth and a "
                         "camera pose")
    sel = (frame.gt_body == body) & (frame.depth > 0)
    if sel.sum() < 3:
        raise InputError(f"body {body} is not visible in the frame")
    grasp = top_down_grasp(visible_points(frame, sel)).grasp
    return grasp.position, float(grasp.yaw), float(grasp.opening)


def planner_grasp_trials(n_scenes: int, config: Any, *, suite: str = "clearing-v1",
                         gripper: Any = None, first: int = 0) -> dict[str, Any]:
    """Execute the planner's grasp for every visible body of ``n_scenes`` scenes; count lifts.

    ``config`` is a ``PlannerConfig`` (its grid cell and gripper); ``gripper`` a simulator
    ``GripperConfig`` (default: the one built from the same ``GripperSpec``); scenes ``first`` to
    ``first + n_scenes - 1``. Returns ``rows`` (one per
    trial) and, for ``feasible`` / ``infeasible`` grasps by the blocking rule, their count ``n``
    and ``lift_rate`` (None without trials).
    """
    from objcomp_replay.planning.manipulation.grasps import grasp_feasible
    from objcomp_replay.sim import CameraConfig, SimWorld, load_scene

    rows = []
    for scene in range(first, first + n_scenes):
        world = SimWorld(load_scene(suite, scene), camera=CameraConfig(width=320, height=240),
                         seed=0, gripper=gripper)
        try:
            frame = world.render()
            if frame.gt_body is None:
                raise InputError("planner_grasp_trials needs frames with ground truth (sim)")
            branch = world.save_branch()
            valid = frame.depth > 0
            for body in world.on_table():
                sel = (frame.gt_body == body) & valid
                if sel.sum() < MIN_VISIBLE_PIXELS:
                    continue
                geo = top_down_grasp(visible_points(frame, sel), (), cell=config.cell)
                others = visible_points(frame, valid & (frame.gt_body >= 0)
                                        & (frame.gt_body != body))
                feasible = grasp_feasible(geo.grasp, others, config.gripper())
                world.restore_branch(branch)
                ex = world.execute_grasp(geo.grasp.position.tolist(), geo.grasp.yaw, geo.grasp.opening,
                                         "off_table")
                rows.append({"scene": scene, "body": int(body), "feasible": bool(feasible),
                             "lifted": body in ex.lifted_bodies,
                             "lifted_alone": list(ex.lifted_bodies) == [body],
                             "opening": geo.grasp.opening})
        finally:
            world.close()
    out: dict[str, Any] = {"rows": rows}
    for key, want in (("feasible", True), ("infeasible", False)):
        chosen = [r for r in rows if r["feasible"] == want]
        out[key] = {"n": len(chosen),
                    "lift_rate": (sum(r["lifted"] for r in chosen) / len(chosen)) if chosen else None}
    return out
