"""The parallel-jaw gripper's dimensions, the only hardware facts grasp planning depends on.

One frozen dataclass read by both sides: the planner (grasp feasibility, the blocking test) and
the simulator's hand (``sim.gripper.GripperConfig`` holds a ``GripperSpec`` and builds its
fingers, palm and finger travel from it). Changing the hand is then one object, not a hunt for
constants.

Which numbers became the one set (issue 23): the planner's (9 cm maximum opening, 12 mm fingers)
rather than the simulator's old ones (10 cm, 10 mm). Taking the simulator's would have changed
the planner's feasibility and blocking tests and so every plan; taking the planner's keeps every
plan bit for bit (and every recorded decision) and moves only the simulated hand, the part the
issue found wrong. The third number, how far each finger opens beyond its contact
(``open_margin``), was a simulator constant; it is a spec number now, read by the simulated hand.
The planner's blocking box (``grasps.blocking_points``: half a finger inside the contact to one
finger thickness outside) is left where it was, deliberately: placing it on the fingers' real
sweep ([open_margin, open_margin + finger_thickness] outside the contact) changes plans, which
this change was asked not to do, and whether the box should move is a planning choice to make
with the blocking rule's own measurement (``evaluation.grasp_trials``, feasible vs infeasible lift
rates) on training suites. Until then the box is a proxy for "a higher neighbour at the contact".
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
    #: max_opening / 2). 12 mm, the simulator's old constant: with 0 (fingers at the contacts,
    #: where the blocking box would hold them) they land on the object's own top edge. Measured on
    #: clearing-v1 scene 0 (training), planner PCA grasps on every visible body, 9 cm / 12 mm
    #: hand: 0 m lifts 4 of 15, 0.012 m lifts 10 of 15 (evaluation.grasp_trials.planner_grasp_trials with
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
