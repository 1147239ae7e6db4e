"""The parallel-jaw gripper's dimensions, the only hardware facts grasp planning depends on.

Kept as one frozen dataclass so the same numbers reach grasp synthesis, the blocking test and the
simulator's gripper; changing the hand is then one object, not a hunt for constants.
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

    def __post_init__(self) -> None:
        for name in ("max_opening", "finger_width", "finger_thickness"):
            if not getattr(self, name) > 0:
                raise InputError(f"GripperSpec.{name} must be positive, got {getattr(self, name)}")
        if self.block_z_tolerance < 0:
            raise InputError("GripperSpec.block_z_tolerance must be non-negative")
