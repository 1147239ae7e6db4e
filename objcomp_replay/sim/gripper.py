"""A floating parallel two-finger gripper held by a fixed constraint, for top-down grasps.

No arm: the paper's planner only needs where a top-down grasp closes and what it lifts, and a
floating hand driven by a constraint is fast and deterministic. Fingers are prismatic links closed
with a small force (5 N holds bricks; 30 N pushes fingers through light objects, docs/field-notes.md).
The gripper frame's origin is the grasp point between the finger pads; its y axis is the closing
direction, so ``yaw`` is the rotation of the closing direction about world z.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from objcomp_replay.planning.manipulation.gripper import GripperSpec

PARK_POSITION = (0.0, 0.0, 1.0)  # above everything and outside the camera's view


@dataclass(frozen=True)
class GripperConfig:
    """Geometry and control of the gripper (metres, newtons, seconds).

    The numbers the planner also reasons with (maximum opening, finger thickness, how far the
    fingers open beyond the contacts) are not repeated here: ``hand`` is the planner's
    ``GripperSpec`` (one set, issue 23), read through the properties below.
    """

    hand: GripperSpec = field(default_factory=GripperSpec)
    finger_depth: float = 0.016  # extent along the gripper x axis
    finger_length: float = 0.05
    tip_below_grasp_point: float = 0.01
    min_tip_height: float = 0.002  # fingertips never go below this over the table
    grip_force: float = 5.0
    open_force: float = 20.0
    finger_speed: float = 0.2
    hold_force: float = 200.0  # constraint force that carries the hand
    friction: float = 1.5
    approach_height: float = 0.12  # lowest height over the table the descent starts from
    #: the descent starts with the fingertips this far above the tallest body under the hand's
    #: footprint (or at approach_height, whichever is higher): never inside an object
    approach_clearance: float = 0.02
    lift_height: float = 0.20
    descend_speed: float = 0.3
    lift_speed: float = 0.5
    carry_speed: float = 1.0
    stop_force: float = 2.0  # upward contact force that ends the descent

    @property
    def max_opening(self) -> float:
        return self.hand.max_opening

    @property
    def finger_thickness(self) -> float:
        return self.hand.finger_thickness

    @property
    def open_margin(self) -> float:
        return self.hand.open_margin

    def palm_half_extents(self) -> list[float]:
        """Half extents of the palm box in the hand frame (x depth, y along closing, z)."""
        return [self.finger_depth / 2, self.max_opening / 2 + self.finger_thickness + 0.005, 0.01]


def yaw_quaternion(yaw: float) -> list[float]:
    return list(p.getQuaternionFromEuler([0.0, 0.0, float(yaw)]))


class FloatingGripper:
    """The hand in one pybullet client; ``step(n)`` advances the world that owns it."""

    def __init__(self, cid: int, step: Callable[[int], None], cfg: GripperConfig = GripperConfig(),
                 on_reset: Callable[[], None] | None = None) -> None:
        self.cid = cid
        self.cfg = cfg
        self._step = step
        self._on_reset = on_reset  # told when the hand is teleported (the world's state changed)
        c = cfg
        half_finger = [c.finger_depth / 2, c.finger_thickness / 2, c.finger_length / 2]
        z_finger = -c.tip_below_grasp_point + c.finger_length / 2
        palm_half = c.palm_half_extents()
        z_palm = -c.tip_below_grasp_point + c.finger_length + 0.01
        grey = [0.3, 0.3, 0.32, 1.0]
        palm_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=palm_half, collisionFramePosition=[0, 0, z_palm],
                                          physicsClientId=cid)
        palm_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=palm_half, visualFramePosition=[0, 0, z_palm],
                                       rgbaColor=grey, physicsClientId=cid)
        cols, viss = [], []
        for side in (1.0, -1.0):
            off = [0.0, side * c.finger_thickness / 2, z_finger]
            cols.append(p.createCollisionShape(p.GEOM_BOX, halfExtents=half_finger, collisionFramePosition=off,
                                               physicsClientId=cid))
            viss.append(p.createVisualShape(p.GEOM_BOX, halfExtents=half_finger, visualFramePosition=off,
                                            rgbaColor=grey, physicsClientId=cid))
        self.body = p.createMultiBody(
            baseMass=0.3, baseCollisionShapeIndex=palm_col, baseVisualShapeIndex=palm_vis,
            basePosition=list(PARK_POSITION),
            linkMasses=[0.05, 0.05], linkCollisionShapeIndices=cols, linkVisualShapeIndices=viss,
            linkPositions=[[0, 0, 0], [0, 0, 0]], linkOrientations=[[0, 0, 0, 1]] * 2,
            linkInertialFramePositions=[[0, 0, z_finger]] * 2, linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2,
            linkParentIndices=[0, 0], linkJointTypes=[p.JOINT_PRISMATIC] * 2,
            linkJointAxis=[[0, 1, 0], [0, -1, 0]], physicsClientId=cid)
        for j in (0, 1):
            p.changeDynamics(self.body, j, lateralFriction=c.friction, spinningFriction=0.01,
                             jointLowerLimit=0.0, jointUpperLimit=c.max_opening / 2, physicsClientId=cid)
        self.constraint = p.createConstraint(self.body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0],
                                             childFramePosition=list(PARK_POSITION),
                                             childFrameOrientation=[0, 0, 0, 1], physicsClientId=cid)
        self.target_pos = np.array(PARK_POSITION, dtype=np.float64)
        self.target_yaw = 0.0
        self.finger_target = c.max_opening / 2
        self.finger_force = c.open_force
        self.reissue_targets()

    # --- low-level control -------------------------------------------------------------------
    def reissue_targets(self) -> None:
        """Send the constraint and finger targets again (needed after restoreState, docs/field-notes.md)."""
        p.changeConstraint(self.constraint, jointChildPivot=self.target_pos.tolist(),
                           jointChildFrameOrientation=yaw_quaternion(self.target_yaw),
                           maxForce=self.cfg.hold_force, physicsClientId=self.cid)
        for j in (0, 1):
            p.setJointMotorControl2(self.body, j, p.POSITION_CONTROL, targetPosition=self.finger_target,
                                    force=self.finger_force, maxVelocity=self.cfg.finger_speed,
                                    physicsClientId=self.cid)

    def set_fingers(self, half_width: float, force: float) -> None:
        self.finger_target = float(np.clip(half_width, 0.0, self.cfg.max_opening / 2))
        self.finger_force = float(force)
        self.reissue_targets()

    def teleport(self, pos: Sequence[float], yaw: float, half_width: float) -> None:
        """Put the hand somewhere at rest, fingers at ``half_width`` (for the approach and parking)."""
        self.target_pos = np.asarray(pos, dtype=np.float64).copy()
        self.target_yaw = float(yaw)
        p.resetBasePositionAndOrientation(self.body, self.target_pos.tolist(), yaw_quaternion(yaw),
                                          physicsClientId=self.cid)
        p.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.cid)
        hw = float(np.clip(half_width, 0.0, self.cfg.max_opening / 2))
        for j in (0, 1):
            p.resetJointState(self.body, j, hw, 0.0, physicsClientId=self.cid)
        self.set_fingers(hw, self.cfg.open_force)
        if self._on_reset is not None:
            self._on_reset()

    def park(self) -> None:
        self.teleport(PARK_POSITION, 0.0, self.cfg.max_opening / 2)

    def position(self) -> np.ndarray:
        return np.array(p.getBasePositionAndOrientation(self.body, physicsClientId=self.cid)[0])

    def finger_positions(self) -> np.ndarray:
        return np.array([p.getJointState(self.body, j, physicsClientId=self.cid)[0] for j in (0, 1)])

    def touching(self, bodies: Sequence[int]) -> bool:
        for b in bodies:
            if p.getContactPoints(bodyA=self.body, bodyB=int(b), physicsClientId=self.cid):
                return True
        return False

    def vertical_contact_force(self, bodies: Sequence[int]) -> float:
        """Upward force the given bodies push on the hand with (what a wrist force sensor feels)."""
        total = 0.0
        for b in bodies:
            for c in p.getContactPoints(bodyA=self.body, bodyB=int(b), physicsClientId=self.cid):
                # c[7] is the contact normal on B pointing towards A; c[9] the normal force
                total += max(0.0, c[7][2]) * c[9]
        return total

    def move_to(self, goal: Sequence[float], speed: float, *, stop_on: Sequence[int] = (),
                settle_steps: int = 10) -> bool:
        """Drive the constraint target to ``goal`` along a minimum-jerk profile of mean ``speed``.

        With ``stop_on``, stop when those bodies push up on the hand with more than
        ``stop_force`` (a force-limited descent: brushing past a neighbour does not stop it, landing
        on top of something does). Returns True if stopped that way. A smooth profile matters: a
        step change of hand velocity shakes held objects out of a 5 N grip.
        """
        dt = 1.0 / 240.0
        goal = np.asarray(goal, dtype=np.float64)
        start = self.target_pos.copy()
        dist = float(np.linalg.norm(goal - start))
        n = max(1, int(np.ceil(dist / (speed * dt))))
        for i in range(1, n + 1):
            tau = i / n
            s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
            self.target_pos = start + (goal - start) * s
            p.changeConstraint(self.constraint, jointChildPivot=self.target_pos.tolist(),
                               jointChildFrameOrientation=yaw_quaternion(self.target_yaw),
                               maxForce=self.cfg.hold_force, physicsClientId=self.cid)
            self._step(1)
            if stop_on and self.vertical_contact_force(stop_on) > self.cfg.stop_force:
                self.target_pos = self.position()
                self.reissue_targets()
                self._step(settle_steps)
                return True
        self._step(settle_steps)
        return False
