"""Determinism across processes, snapshots and branches that continue identically, task rewards."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from objcomp_replay.errors import InputError
from objcomp_replay.sim import CameraConfig, ObjectSpec, PartSpec, SceneSpec, SimWorld, load_scene
from objcomp_replay.evaluation.grasp_trials import ground_truth_grasp
from objcomp_replay.tasks import get_task
from objcomp_replay.types import GraspExecution

EPISODE = textwrap.dedent('''
    import hashlib
    from objcomp_replay.sim import CameraConfig, SimWorld, load_scene
    from objcomp_replay.evaluation.grasp_trials import ground_truth_grasp

    def run_episode(suite, index, seed, steps):
        """Hash of frames, snapshots and grasp outcomes of a greedy biggest-object-first episode."""
        h = hashlib.sha256()
        with SimWorld(load_scene(suite, index), camera=CameraConfig(320, 240, noise=True), seed=seed) as w:
            for _ in range(steps):
                f = w.render()
                for a in (f.rgb, f.depth, f.gt_body, f.gt_part):
                    h.update(a.tobytes())
                h.update(w.snapshot().tobytes())
                vis = w.on_table()
                if not vis:
                    break
                b = max(vis, key=lambda b: (int((f.gt_body == b).sum()), -b))
                pos, yaw, op = ground_truth_grasp(f, b)
                ex = w.execute_grasp(pos, yaw, op, "red_box" if w.objects[b].fully_red else "off_table")
                h.update(repr(ex).encode())
        return h.hexdigest()
''')
namespace: dict = {}
exec(EPISODE, namespace)
run_episode = namespace["run_episode"]


@pytest.mark.slow
def test_same_scene_and_seed_is_bit_identical_in_a_fresh_process():
    script = EPISODE + "\nprint(run_episode('search-v1', 2, 7, 2))\n"
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=300)
    assert out.stdout.strip().splitlines()[-1] == run_episode("search-v1", 2, 7, 2)


def test_different_seeds_give_different_scenes():
    spec = load_scene("clearing-v1", 0)
    with SimWorld(spec, camera=CameraConfig(320, 240), seed=0) as a, SimWorld(spec, camera=CameraConfig(320, 240), seed=1) as b:
        assert not np.array_equal(a.snapshot(), b.snapshot())
        assert a.objects.keys() == b.objects.keys()  # two worlds live side by side in one process


def _greedy_step(world: SimWorld) -> tuple[GraspExecution, np.ndarray, np.ndarray]:
    f = world.render()
    b = max(world.on_table(), key=lambda b: (int((f.gt_body == b).sum()), -b))
    pos, yaw, op = ground_truth_grasp(f, b)
    ex = world.execute_grasp(pos, yaw, op, "green_box")
    return ex, world.snapshot(), world.render().depth


def test_snapshot_restore_continues_identically_here_and_in_a_fresh_world():
    spec = load_scene("search-v1", 1)
    with SimWorld(spec, camera=CameraConfig(320, 240), seed=0) as world:
        _greedy_step(world)
        state = world.snapshot()
        first = _greedy_step(world)  # the live continuation after the snapshot
        world.restore_snapshot(state)
        again = _greedy_step(world)
        world.step(100)  # disturb the caches, then restore once more
        world.restore_snapshot(state)
        third = _greedy_step(world)
        with SimWorld(spec, camera=CameraConfig(320, 240), seed=0) as fresh:
            fresh.restore_snapshot(state)
            other = _greedy_step(fresh)
    for cont in (again, third, other):
        assert cont[0] == first[0]
        assert np.array_equal(cont[1], first[1])
        assert np.array_equal(cont[2], first[2])


def test_snapshot_is_idempotent_and_a_restored_state_renders_the_recorded_noisy_frame():
    spec = load_scene("search-v1", 4)
    cam = CameraConfig(320, 240, noise=True)
    with SimWorld(spec, camera=cam, seed=2) as world:
        _greedy_step(world)
        recorded_frame = world.render()
        state = world.snapshot()
        assert np.array_equal(world.snapshot(), state)  # nothing moved: the same array
        world.render()
        assert np.array_equal(world.snapshot(), state)  # rendering does not move anything
        recorded_next = _greedy_step(world)
    with SimWorld(spec, camera=cam, seed=2) as fresh:  # a replay branching at that step
        fresh.restore_snapshot(state)
        frame = fresh.render()
        assert np.array_equal(frame.depth, recorded_frame.depth) and np.array_equal(frame.rgb, recorded_frame.rgb)
        assert np.array_equal(fresh.snapshot(), state)
        branch_next = _greedy_step(fresh)
    assert branch_next[0] == recorded_next[0] and np.array_equal(branch_next[1], recorded_next[1])
    assert np.array_equal(branch_next[2], recorded_next[2])


def test_save_restore_branch_continues_identically():
    with SimWorld(load_scene("clearing-v1", 4), camera=CameraConfig(320, 240), seed=3) as world:
        bp = world.save_branch()
        runs = []
        for _ in range(2):  # the second run starts from caches the first one dirtied
            world.restore_branch(bp)
            runs.append([_greedy_step(world) for _ in range(2)])
        for run in runs[1:]:
            for (ex, snap, depth), (ex0, snap0, depth0) in zip(run, runs[0]):
                assert ex == ex0 and np.array_equal(snap, snap0) and np.array_equal(depth, depth0)
        assert world.sim_time == runs[0][-1][1][0]


def test_bad_snapshot_and_branch_raise_input_error():
    with SimWorld(load_scene("clearing-v1", 0), camera=CameraConfig(320, 240), seed=0) as world:
        with pytest.raises(InputError, match="snapshot"):
            world.restore_snapshot(np.zeros(7))
        with pytest.raises(InputError):
            world.restore_branch("not a branch")


def _scene(objects: list[ObjectSpec], task: str) -> SceneSpec:
    return SceneSpec("test", 0, task, 11, objects, drop_radius=0.12)


def _grasp_body(world: SimWorld, body: int, destination: str) -> GraspExecution:
    pos, yaw, op = ground_truth_grasp(world.render(), body)
    return world.execute_grasp(pos, yaw, op, destination)


def test_search_rewards_red_box_plus_minus_and_green_box_zero():
    objects = [ObjectSpec(kind="brick", name="red", parts=[PartSpec("2x1", "red")]),
               ObjectSpec(kind="composite", name="mixed", parts=[PartSpec("2x1", "red"),
                                                                 PartSpec("2x1", "blue", offset=(0.032, 0, 0))]),
               ObjectSpec(kind="cylinder", name="blue", color="blue", radius=0.015, height=0.03)]
    with SimWorld(_scene(objects, "search"), seed=0) as world:
        by_name = {info.name: b for b, info in world.objects.items()}
        assert world.objects[by_name["red"]].fully_red and not world.objects[by_name["mixed"]].fully_red
        ex = _grasp_body(world, by_name["red"], "red_box")
        assert ex.success and get_task("search").reward(ex, world) == 1.0
        ex = _grasp_body(world, by_name["mixed"], "red_box")
        assert ex.success and get_task("search").reward(ex, world) == -1.0
        ex = _grasp_body(world, by_name["blue"], "green_box")
        assert ex.success and get_task("search").reward(ex, world) == 0.0
        assert world.on_table() == []
        assert get_task("search").reward(GraspExecution(False, [], "red_box"), world) == 0.0


def test_clearing_rewards_one_per_object_moved_off_the_table():
    objects = [ObjectSpec(kind="brick", name=f"b{i}", parts=[PartSpec("2x1", c)])
               for i, c in enumerate(("green", "yellow"))]
    with SimWorld(_scene(objects, "clearing"), seed=0) as world:
        total = 0.0
        for b in list(world.objects):
            ex = _grasp_body(world, b, "off_table")
            total += get_task("clearing").reward(ex, world)
        assert total == 2.0 and world.on_table() == []
        with pytest.raises(InputError, match="clearing"):
            get_task("sorting").reward(ex, world)
