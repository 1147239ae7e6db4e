"""PlannerConfig: every planning parameter in one flat, recordable dataclass.

Flat (numbers and strings only) because the episode runner records it with ``asdict`` in the
EpisodeConfig and rebuilds it with ``PlannerConfig.from_record(recorded)``; the parameter objects
the modules take (GripperSpec, SuccessParams, AttributeParams) are built from it on demand. A
field added after recordings were made has a legacy value in ``LEGACY_FIELDS``: a recording
without the field was planned with that value and replays with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from objcomp_replay.errors import InputError
from objcomp_replay.planning.ppgi.settings import PPGISettings
from objcomp_replay.planning.manipulation.attributes import AttributeParams
from objcomp_replay.planning.manipulation.grasps import DEFAULT_CELL
from objcomp_replay.planning.manipulation.gripper import GripperSpec
from objcomp_replay.planning.manipulation.quality import DEFAULT_LINE_TOLERANCE
from objcomp_replay.planning.manipulation.success import LEGACY_QUALITY_EXPONENT, SuccessParams

#: fields added after episodes were first recorded -> the value those recordings were planned with
LEGACY_FIELDS: dict[str, float] = {"quality_exponent": LEGACY_QUALITY_EXPONENT}


@dataclass(frozen=True)
class PlannerConfig:
    """Parameters of grasps, the POMDP model, the PPGI solver and the action set."""

    # PPGI (paper-like sizes; time_budget_s stays None by default: a wall-clock budget would
    # make decisions depend on machine load and break replay determinism). Kept after measuring
    # the value-versus-time curve (benchmarks/planning_model_eval.py --curve
    # "4,4,300,12;6,4,300,12;5,6,300,16" --scenes 2 --trials 3; synthetic training-safe piles):
    # mean reward 1.75 / 1.75 / 1.58 (+-0.5). With the compiled layer step (issue 14) these cost
    # 0.38 / 0.71 / 0.81 s CPU per decision (before it 0.96 / 2.10 / 2.47 s), so all three now fit
    # the 2 s per decision; the deeper and the wider plan still gain nothing measurable, so the
    # cheapest stays the default. Re-checked with the package's own model protocol and the
    # registry's methods (the benchmark's drifted copy of both is gone), same command, same
    # piles: 2.67 / 2.17 / 2.08 (standard error 0.63-0.71, 12 episodes each; 0.29 / 0.40 /
    # 0.57 s CPU per decision on a loaded 2-core machine; 7 / 8 / 7 filter misses): the larger
    # plans gain nothing, the sizes do not change.
    horizon: int = 4
    width: int = 4
    n_particles: int = 300
    iterations: int = 12
    discount: float = 0.9  # < 1: receding-horizon plans otherwise defer sure rewards (benchmarks/planning_model_eval.py)
    time_budget_s: float | None = PPGISettings.time_budget_s
    # restricted action set: at most this many hypothesis grasps (each with its destinations)
    max_grasps: int = 10
    # grasp geometry (defaults: the grasp and quality modules' own)
    cell: float = DEFAULT_CELL
    line_tolerance: float = DEFAULT_LINE_TOLERANCE
    # the hand: defaults are GripperSpec's, the one set the simulated hand is built from too
    max_opening: float = GripperSpec.max_opening
    finger_width: float = GripperSpec.finger_width
    finger_thickness: float = GripperSpec.finger_thickness
    block_z_tolerance: float = GripperSpec.block_z_tolerance
    # grasp success: defaults are SuccessParams' (declared and explained there)
    p_max: float = SuccessParams.p_max
    occlusion_decay: float = SuccessParams.occlusion_decay
    quality_exponent: float = SuccessParams.quality_exponent  # success.py: chosen against the physics
    same_position_tol: float = SuccessParams.same_position_tol
    same_yaw_tol: float = SuccessParams.same_yaw_tol
    same_opening_tol: float = SuccessParams.same_opening_tol
    same_occlusion_tol: float = SuccessParams.same_occlusion_tol
    # colour attribute and its observation: defaults are AttributeParams'
    obs_a: float = AttributeParams.obs_a
    obs_b: float = AttributeParams.obs_b
    hidden_part_red: float = AttributeParams.hidden_part_red
    observed_red_threshold: float = AttributeParams.observed_red_threshold
    max_readings: int = AttributeParams.max_readings
    revealed_occlusion: float = AttributeParams.revealed_occlusion
    # an action that cannot apply in a state (nothing revealed to grasp) costs this much, so the
    # solver never prefers it to an equivalent real action
    invalid_action_penalty: float = 0.01

    def __post_init__(self) -> None:
        for name in ("horizon", "width", "n_particles", "iterations", "max_grasps"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"PlannerConfig.{name} must be >= 1, got {getattr(self, name)}")
        if not 0.0 < self.discount <= 1.0:
            raise InputError(f"PlannerConfig.discount must be in (0, 1], got {self.discount}")
        self.gripper(), self.success(), self.attributes()  # validate the grouped parameters

    @classmethod
    def from_record(cls, recorded: dict[str, Any]) -> PlannerConfig:
        """The planner of a recorded episode config: its fields, and for a field it lacks (a
        recording made before that field existed) the value it was planned with
        (``LEGACY_FIELDS``). An empty record (no planner recorded) is such a recording too."""
        return cls(**{**LEGACY_FIELDS, **dict(recorded)})

    def solver(self) -> PPGISettings:
        """The PPGI settings of these parameters -- the one place a manipulation plan's solver is
        configured (``PPGI.from_settings``). No estimate past the horizon (``rollout_depth`` 0):
        the manipulation POMDP declares its horizon covers the task (see ``ManipulationPOMDP``)."""
        return PPGISettings(horizon=self.horizon, width=self.width, n_particles=self.n_particles,
                            iterations=self.iterations, discount=self.discount,
                            time_budget_s=self.time_budget_s, rollout_depth=0)

    def gripper(self) -> GripperSpec:
        return GripperSpec(max_opening=self.max_opening, finger_width=self.finger_width,
                           finger_thickness=self.finger_thickness,
                           block_z_tolerance=self.block_z_tolerance)

    def success(self) -> SuccessParams:
        return SuccessParams(p_max=self.p_max, occlusion_decay=self.occlusion_decay,
                             quality_exponent=self.quality_exponent,
                             same_position_tol=self.same_position_tol,
                             same_yaw_tol=self.same_yaw_tol,
                             same_opening_tol=self.same_opening_tol,
                             same_occlusion_tol=self.same_occlusion_tol)

    def attributes(self) -> AttributeParams:
        return AttributeParams(obs_a=self.obs_a, obs_b=self.obs_b,
                               hidden_part_red=self.hidden_part_red,
                               observed_red_threshold=self.observed_red_threshold,
                               max_readings=self.max_readings,
                               revealed_occlusion=self.revealed_occlusion)
