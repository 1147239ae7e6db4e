"""The parallel-jaw gripper's dimensions, the only hardware facts grasp planning depends on.

One frozen dataclass read by both sides: the planner (grasp feasibility, the blocking test) and
the simulator's hand (``sim.gripper.GripperConfig`` holds a ``GripperSpec`` and builds its
fingers, palm and finger travel from it). Changing the hand is then one object, not a hunt for
constants.

Which numbers became the one set (issue 23): the planner's (9 cm maximum opening, 12 mm fingers)
rather than the simulator's old ones (10 cm, 10 mm). Taking the simulator's would have changed
the planner's feasibility and blocking tests and so every plan; taking the planner's keeps every
plan bit for bit (and ``verify`` of recordings, which carry their planner numbers anyway) and
moves only the simulated hand, which is the part the issue found wrong. The third number, how far
each finger opens beyond its contact (``open_margin``), was a simulator constant the planner did
not know (the fingers opened 2 x 12 mm wider than planned); it is now here, and the blocking box
is placed from it (see ``planning.manipulation.grasps.blocking_points``), so the box moved
12 mm outwards to where the simulated fingers really descend: plans whose blockers sit in the
old or new box change (new recordings only; a recording without the field replays with 0, its
old box, ``PlannerConfig.from_recorded``).
"""

from __future__ import annotations

from dataclasses import dataclass

from objcomp_replay.errors import InputError


@dataclass(frozen=True)
class GripperSpec:
    """A top-down two-finger gripper (defaults: a Franka/WSG-like hand, 9 cm maximum opening)."""

    max_opening: float = 0.09  # widest finger distance, metres; wider grasps are infeasible
    finger_width: float = 0.02  # pad extent across the closing direction
    finger_thickness: float = 0.012  # finger extent along the closing direction, outside the contact
    block_z_tolerance: float = 0.004  # points less than this above a contact do not block it
    # (sensor noise on a flat top would otherwise make every object block itself)
    #: how far each finger's inner face stands outside its contact while the hand descends
    #: (metres; the simulator opens to opening / 2 + open_margin per side, capped at
    #: max_opening / 2). The finger then sweeps [open_margin, open_margin + finger_thickness]
    #: outwards of the contact, and the planner's blocking box covers that plus half a finger
    #: inwards (contact-position error). 12 mm, the simulator's old constant: with 0 (the
    #: planner's old implied box) the fingers land on the object's own top edge. Measured on
    #: clearing-v1 scene 0 (training), planner PCA grasps on every visible body, 9 cm / 12 mm
    #: hand: 0 m lifts 4 of 15, 0.012 m lifts 10 of 15 (sim.grasp_trials.planner_grasp_trials with
    #: GripperConfig(hand=GripperSpec(open_margin=m))).
    open_margin: float = 0.012

    def __post_init__(self) -> None:
        for name in ("max_opening", "finger_width", "finger_thickness"):
            if not getattr(self, name) > 0:
                raise InputError(f"GripperSpec.{name} must be positive, got {getattr(self, name)}")
        if self.block_z_tolerance < 0:
            raise InputError("GripperSpec.block_z_tolerance must be non-negative")
        if not 0.0 <= self.open_margin < self.max_opening / 2:
            raise InputError(f"GripperSpec.open_margin must be in [0, max_opening / 2), "
                             f"got {self.open_margin}")
