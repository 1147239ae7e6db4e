"""The simulated world: pybullet tabletop scenes, a Kinect-like camera, a floating gripper, tasks.

``SimWorld(load_scene("search-v1", 3), seed=0)`` builds a settled scene; ``render()`` gives a
``types.Frame`` with ground truth, ``execute_grasp`` a ``types.GraspExecution``; the paper's
rewards are ``objcomp_replay.tasks.get_task(task).reward``. See ``world.py`` for the determinism and branching guarantees.
"""

from objcomp_replay.sim.quiet_import import import_pybullet_quietly

import_pybullet_quietly()

from objcomp_replay.sim.camera import CameraConfig  # noqa: E402 - after the quiet import
from objcomp_replay.sim.objects import ObjectInfo
from objcomp_replay.sim.scene_spec import ObjectSpec, PartSpec, SceneSpec, available_suites, load_scene, load_suite
from objcomp_replay.sim.world import BranchPoint, SimError, SimWorld

__all__ = ["BranchPoint", "CameraConfig", "ObjectInfo", "ObjectSpec", "PartSpec", "SceneSpec", "SimError",
           "SimWorld", "available_suites", "load_scene", "load_suite"]

