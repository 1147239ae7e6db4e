"""The top-down grasp-and-place routine of the floating gripper.

Sequence: appear above (x, y) with the fingertips clear of the tallest body under the hand's
footprint (``approach_start_height``; never inside an object) and the fingers open
``GripperSpec.open_margin`` per side wider than asked, descend until a finger touches something or the closing height is reached (the fingertips reach ``tip_below_grasp_point`` lower, never
below the table), close with the
grip force, lift 20 cm, see which bodies rose with the hand, carry them over the destination,
release and let the scene settle. "Which bodies rose" is measured, not assumed: closing across the
seam of two touching objects often lifts both, and the planner's observation model needs to know.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from objcomp_replay.types import GraspExecution

if TYPE_CHECKING:  # pragma: no cover
    from objcomp_replay.sim.world import SimWorld

CARRY_HEIGHT = 0.2  # hand height over the table while carrying
RELEASE_HEIGHT = 0.12  # hand height over the table (or box floor) when letting go
LIFT_FRACTION = 0.4  # a body whose lowest point rose this share of the lift went up with the hand
CLOSE_STEPS = 72  # 0.3 s: the fingers close at finger_speed and the grip force builds up


def approach_start_height(world: "SimWorld", x: float, y: float, hand_yaw: float) -> float:
    """Height of the grasp point the descent starts from: ``approach_height``, or higher so that
    the fingertips stand ``approach_clearance`` above the tallest body whose bounding box meets the
    hand's footprint (the palm's rectangle at this yaw, a box over the whole height).

    Bounding boxes overestimate a tilted body's top, so the start is never lower than needed.
    Only movable objects and the two destination boxes count (the table is below every start).
    """
    c = world.gripper.cfg
    hx, hy, _ = c.palm_half_extents()
    cy, sy = abs(np.cos(hand_yaw)), abs(np.sin(hand_yaw))
    ex, ey = cy * hx + sy * hy, sy * hx + cy * hy  # the rotated rectangle's axis-aligned extents
    top = 0.0
    for body in [*world.object_ids, world.red_box, world.green_box]:
        lo, hi = world.body_aabb(body)
        if lo[0] <= x + ex and hi[0] >= x - ex and lo[1] <= y + ey and hi[1] >= y - ey:
            top = max(top, float(hi[2]))
    return max(c.approach_height, top + c.approach_clearance + c.tip_below_grasp_point)


def run_top_down_grasp(world: "SimWorld", position: np.ndarray, yaw: float, opening: float,
                       destination: str) -> GraspExecution:
    g = world.gripper
    c = g.cfg
    t0 = world.sim_time
    objects = world.object_ids
    half_open = min(c.max_opening / 2, max(opening, 0.0) / 2 + c.open_margin)
    z_close = max(float(position[2]), c.min_tip_height + c.tip_below_grasp_point)
    x, y = float(position[0]), float(position[1])

    # approach and descend
    hand_yaw = yaw - np.pi / 2  # the hand closes along its own y axis; ``yaw`` is the closing direction
    g.teleport([x, y, approach_start_height(world, x, y, hand_yaw)], hand_yaw, half_open)
    world.step(5)
    g.move_to([x, y, z_close], c.descend_speed, stop_on=objects)

    # close and lift
    before = {b: world.body_aabb(b)[0][2] for b in objects}
    g.set_fingers(0.0, c.grip_force)
    world.step(CLOSE_STEPS)
    g.move_to([x, y, z_close + c.lift_height], c.lift_speed, settle_steps=30)
    lifted = [b for b in objects if world.body_aabb(b)[0][2] - before[b] > LIFT_FRACTION * c.lift_height]

    placed: list[int] = []
    if lifted:
        goal = world.destination_point(destination)
        g.move_to([x, y, CARRY_HEIGHT + z_close], c.lift_speed, settle_steps=0)
        g.move_to([goal[0], goal[1], CARRY_HEIGHT + z_close], c.carry_speed, settle_steps=10)
        g.move_to([goal[0], goal[1], RELEASE_HEIGHT], c.lift_speed, settle_steps=10)
    g.set_fingers(c.max_opening / 2, c.open_force)
    world.step(60)
    g.move_to(g.target_pos + np.array([0.0, 0.0, 0.08]), c.lift_speed, settle_steps=0)
    g.park()
    world.settle(max_s=3.0)
    if lifted:
        placed = [b for b in lifted if world.location(b) == destination]
    return GraspExecution(success=bool(placed), lifted_bodies=sorted(lifted), destination=destination,
                          n_lifted=len(lifted), placed_bodies=sorted(placed),
                          duration_s=world.sim_time - t0)
