"""Simulated-world timings: scene build and settle, render at 640x480 and 320x240, grasps in clutter
and on isolated objects.

Run: ``.venv/bin/python benchmarks/sim_bench.py [--scenes N]``. Prints medians and writes
``benchmarks/results/sim_bench.json``. Render costs are also given as ratios against the clean
320x240 render measured in the same run (the machine is shared, so absolute times are noisy).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import pybullet as p

from objcomp_replay.sim import CameraConfig, ObjectSpec, SceneSpec, SimWorld, load_suite
from objcomp_replay.evaluation.grasp_trials import ground_truth_grasp

RESULTS = Path(__file__).resolve().parent / "results"


def timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def cpu_timed(fn):
    """(wall s, this process's CPU s, result): CPU time is what matters on a shared 2-core box."""
    t, c = time.perf_counter(), time.process_time()
    out = fn()
    return time.perf_counter() - t, time.process_time() - c, out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=4, help="scenes per suite")
    ap.add_argument("--renders", type=int, default=5, help="renders per resolution and scene")
    ap.add_argument("--isolated", type=int, default=20, help="isolated-object grasp trials")
    args = ap.parse_args(argv)

    build, settle_sim, redrops, n_objects = [], [], [], []
    render = {"640x480": [], "320x240": [], "640x480 noisy": [], "320x240 noisy": []}
    render_cpu: dict[str, list[float]] = {k: [] for k in render}
    grasp_cpu: list[float] = []
    grasp_wall, grasp_sim, grasp_ok, grasp_multi = [], [], 0, 0
    for suite in ("search-v1", "clearing-v1"):
        for spec in load_suite(suite)[: args.scenes]:
            dt, world = timed(lambda: SimWorld(spec, camera=CameraConfig(640, 480), seed=0))
            with world:
                build.append(dt)
                settle_sim.append(world.sim_time)
                redrops.append(world.redrops)
                n_objects.append(len(world.objects))
                for (w, h) in ((640, 480), (320, 240)):
                    for noise in (False, True):
                        world.camera = CameraConfig(w, h, noise=noise)
                        key = f"{w}x{h}" + (" noisy" if noise else "")
                        for _ in range(args.renders):
                            wall, cpu, _ = cpu_timed(world.render)
                            render[key].append(wall)
                            render_cpu[key].append(cpu)
                world.camera = CameraConfig(320, 240)
                frame = world.render()
                target = max(world.on_table(), key=lambda b: world.body_aabb(b)[1][2])
                pos, yaw, opening = ground_truth_grasp(frame, target)
                t0 = world.sim_time
                dt, cpu, ex = cpu_timed(lambda: world.execute_grasp(pos, yaw, opening, "off_table"))
                grasp_wall.append(dt)
                grasp_cpu.append(cpu)
                grasp_sim.append(world.sim_time - t0)
                grasp_ok += int(target in ex.lifted_bodies and ex.success)
                grasp_multi += int(ex.n_lifted > 1)

    iso_ok, iso_wall = 0, []
    kinds: dict[str, list[ObjectSpec]] = {}
    for scene in load_suite("search-v1"):
        for o in scene.objects:
            kinds.setdefault(o.kind, []).append(o)
    names = sorted(kinds)
    rng = np.random.default_rng(0)
    for k in range(args.isolated):
        pool = kinds[names[k % len(names)]]
        obj = pool[int(rng.integers(len(pool)))]
        with SimWorld(SceneSpec("isolated", k, "search", 100 + k, [obj], drop_radius=0.1),
                      camera=CameraConfig(320, 240), seed=k) as world:
            (body,) = world.objects
            pos, yaw, opening = ground_truth_grasp(world.render(), body)
            dt, ex = timed(lambda: world.execute_grasp(pos, yaw, opening, "green_box"))
            iso_wall.append(dt)
            iso_ok += int(ex.success and ex.lifted_bodies == [body])

    med = statistics.median
    base = med(render["320x240"])
    res = {
        "scenes": len(build),
        "objects_per_scene_median": med(n_objects),
        "build_and_settle_s_median": med(build),
        "build_and_settle_s_max": max(build),
        "settle_sim_s_median": med(settle_sim),
        "redropped_objects_per_scene_mean": statistics.mean(redrops),
        "render_s_median": {k: med(v) for k, v in render.items()},
        "render_cpu_s_median": {k: med(v) for k, v in render_cpu.items()},
        "render_ratio_vs_320x240": {k: med(v) / base for k, v in render.items()},
        "grasp_wall_s_median": med(grasp_wall),
        "grasp_cpu_s_median": med(grasp_cpu),
        "grasp_sim_s_median": med(grasp_sim),
        "grasps": len(grasp_wall),
        "grasps_target_lifted_and_placed": grasp_ok,
        "grasps_lifting_several": grasp_multi,
        "isolated_grasps": args.isolated,
        "isolated_grasp_success_rate": iso_ok / max(args.isolated, 1),
        "isolated_grasp_wall_s_median": med(iso_wall) if iso_wall else None,
        "python": platform.python_version(),
        "pybullet_api": p.getAPIVersion(),
    }
    print(f"scenes: {res['scenes']} (median {res['objects_per_scene_median']} objects)")
    print(f"build + settle: median {res['build_and_settle_s_median']:.3f} s, max {res['build_and_settle_s_max']:.3f} s "
          f"(median {res['settle_sim_s_median']:.2f} s simulated; {res['redropped_objects_per_scene_mean']:.2f} re-drops/scene)")
    for k in render:
        print(f"render {k:>14}: {res['render_s_median'][k] * 1e3:7.1f} ms wall, {res['render_cpu_s_median'][k] * 1e3:6.1f} ms CPU "
              f"({res['render_ratio_vs_320x240'][k]:.2f}x the clean 320x240)")
    print(f"grasp in clutter (top-most object, true PCA grasp): median {res['grasp_wall_s_median']:.3f} s wall, "
          f"{res['grasp_cpu_s_median']:.3f} s CPU, "
          f"{res['grasp_sim_s_median']:.2f} s simulated; target lifted and placed {grasp_ok}/{len(grasp_wall)}, "
          f"several lifted {grasp_multi}")
    if iso_wall:
        print(f"isolated objects (all four kinds in turn): {iso_ok}/{args.isolated} grasped and placed, "
              f"median {res['isolated_grasp_wall_s_median']:.3f} s wall per grasp")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "sim_bench.json").write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {RESULTS / 'sim_bench.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
