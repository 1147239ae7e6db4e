"""Scaling benchmark: episodes and replays per minute on the local pool and on Ray, in one run.

For each of local 1 worker, local 2 workers, Ray 1 worker and Ray 2 workers (one local Ray
instance, started here with this machine's cores, no dashboard):
  - warm the workers (Ray: start the actors and wait until warm; then one untimed episode per
    worker so imports, pair models and numba kernels are loaded everywhere);
  - episodes per minute: a batch of small episodes (default 4 search episodes, one per method,
    2 steps, 320x240, MCAP only) through ``sim.batch.run_batch``;
  - replays per minute: ``verify`` (perception included) of that batch's recordings through
    ``replay.parallel.verify_many``.
Ray's fixed overhead: ``ray.init`` start-up; actor start-up to warm; per-task latency of an empty
job on warm actors (mean over 20 sequential round trips), against the same for the local pool.
Start-up amortisation: on a fresh single worker, the time from submitting an episode to its first
recorded step, for the worker's first episode (paying actor/process start, imports, pair models,
numba kernels) and for its second (the same config, so the same work): target first/second >= 2.
Targets: Ray within 10% of the local pool's throughput at 2 workers. Also measured: the local pool
with the libraries' default thread counts instead of one thread per worker (the effect of
``execution.warm.WORKER_THREADS``).

The machine may be shared: the 1-minute load average is recorded before and after every
measurement; throughput figures are only comparable within one run.
Figures are printed and written to benchmarks/results/scaling_bench.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from objcomp_replay.sim.batch import run_batch  # noqa: E402
from objcomp_replay.sim.runner import make_config, run_episode  # noqa: E402
from objcomp_replay.execution import Job, LocalBackend, run_jobs  # noqa: E402
from objcomp_replay.execution.ray_backend import RayBackend, import_ray  # noqa: E402
from objcomp_replay.replay.parallel import episode_paths, verify_many  # noqa: E402
from objcomp_replay.methods import builtin_names  # noqa: E402

METHODS = tuple(builtin_names())  # the paper's four


def load() -> float:
    return round(os.getloadavg()[0], 2)


def noop() -> int:
    return 0


def first_step_at(config, out_dir: Path) -> float:
    """Job body: run the episode; the wall-clock time (epoch s) its first step was recorded."""
    stamps: list[float] = []
    run_episode(config, Path(out_dir), rrd=False, on_step=lambda rec: stamps.append(time.time()))
    return stamps[0]


def latency(backend, n: int = 20) -> float:
    """Mean seconds per empty job, submitted one at a time to warm workers."""
    t0 = time.perf_counter()
    for i in range(n):
        run_jobs(backend, [Job(f"noop{i}", noop)])
    return (time.perf_counter() - t0) / n


def time_to_first_step(make_backend, config, out: Path) -> dict[str, float]:
    """First and second episode on one fresh worker: submit -> first recorded step, seconds."""
    t_create = time.time()
    with make_backend() as backend:
        times = []
        for k in range(2):
            t_submit = t_create if k == 0 else time.time()
            (res,) = run_jobs(backend, [Job(f"start{k}", first_step_at, {"config": config},
                                            out_dir=out / f"start{k}")])
            assert res.ok, res.error
            times.append(res.value - t_submit)
    return {"first_s": times[0], "second_s": times[1], "first_over_second": times[0] / times[1]}


def warm(backend, warm_configs, out: Path) -> None:
    res = run_batch(warm_configs, out, progress=False, rrd=False, backend=backend)
    assert not res.errors, res.errors


def timed(backend, configs, out: Path) -> dict[str, float]:
    """One timed batch and the verify of its recordings; wall-clock rates and the load around."""
    rec = {"load_before": load()}
    t0 = time.perf_counter()
    res = run_batch(configs, out, progress=False, rrd=False, backend=backend)
    elapsed = time.perf_counter() - t0
    assert not res.errors, res.errors
    paths = episode_paths(out)
    t0 = time.perf_counter()
    results = verify_many(paths, backend=backend)
    replay_s = time.perf_counter() - t0
    assert all(r is not None and r.ok for _, r, _ in results), [e for _, _, e in results]
    rec.update({"batch_s": elapsed, "episodes_per_min": 60 * len(configs) / elapsed,
                "replay_s": replay_s, "replays_per_min": 60 * len(paths) / replay_s,
                "load_after": load()})
    return rec


def summary(name: str, rounds: list[dict[str, float]], backend) -> dict[str, object]:
    """Mean rates over the rounds, the per-task latency, and a printed line."""
    rec: dict[str, object] = {
        "rounds": rounds,
        "episodes_per_min": sum(r["episodes_per_min"] for r in rounds) / len(rounds),
        "replays_per_min": sum(r["replays_per_min"] for r in rounds) / len(rounds),
        "task_latency_s": latency(backend)}
    loads = [r["load_before"] for r in rounds] + [rounds[-1]["load_after"]]
    print(f"{name:>8}: {rec['episodes_per_min']:6.2f} episodes/min, "
          f"{rec['replays_per_min']:6.2f} replays/min, task latency "
          f"{1000 * rec['task_latency_s']:.1f} ms (load {min(loads)}..{max(loads)})")
    return rec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="search")
    ap.add_argument("--steps", type=int, default=2)
    ap.add_argument("--episodes", type=int, default=4, help="timed episodes per setting")
    ap.add_argument("--resolution", default="320x240")
    ap.add_argument("--rounds", type=int, default=1,
                    help="A-B-C-C-B-A round pairs of the 2-worker comparison")
    args = ap.parse_args()
    width, height = (int(v) for v in args.resolution.split("x"))

    def config(i: int, method: str, steps: int = args.steps):
        return make_config(args.task, method, i, i, max_steps=steps, width=width, height=height)

    configs = [config(i // len(METHODS), METHODS[i % len(METHODS)]) for i in range(args.episodes)]
    warm_configs = [config(10 + k, "max-utility", 1) for k in range(2)]
    start_config = config(0, "max-utility", 1)
    ray = import_ray()
    report: dict[str, object] = {"machine": platform.node(), "cpus": os.cpu_count(),
                                 "python": platform.python_version(), "ray": ray.__version__,
                                 "task": args.task, "steps": args.steps,
                                 "resolution": args.resolution, "load_start": load()}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        settings: dict[str, dict[str, object]] = {}
        with LocalBackend(1) as backend:  # the driver process itself, the default
            warm(backend, warm_configs[:1], out / "warm_local1")
            settings["local1"] = summary("local 1", [timed(backend, configs, out / "local1")],
                                         backend)
        t0 = time.perf_counter()
        ray.init(address="local", num_cpus=os.cpu_count(), include_dashboard=False,
                 log_to_driver=False,
                 runtime_env={"env_vars": {"PYTHONPATH": str(HERE.parent)}})
        ray_start = time.perf_counter() - t0
        try:
            overhead: dict[str, object] = {"ray_init_s": ray_start}
            with RayBackend(workers=1) as backend:
                t0 = time.perf_counter()
                backend.warm_up()
                overhead["actors1_warm_s"] = time.perf_counter() - t0
                warm(backend, warm_configs[:1], out / "warm_ray1")
                settings["ray1"] = summary("ray 1", [timed(backend, configs, out / "ray1")],
                                           backend)
            # the comparison that has a target, and the pool with the libraries' default thread
            # counts (the effect of execution.warm.WORKER_THREADS): all warm at once, rounds in
            # the order A B C C B A so a drift of the machine's load weighs on all alike
            with LocalBackend(2) as local2, RayBackend(workers=2) as ray2, \
                    LocalBackend(2, threads=None) as free:
                t0 = time.perf_counter()
                info = ray2.warm_up()
                overhead["actors2_warm_s"] = time.perf_counter() - t0
                overhead["actor_import_s"] = [i["warm_s"] for i in info]
                overhead["actor_threads"] = [i["threads"] for i in info]
                backends = {"local2": local2, "ray2": ray2, "local2_default_threads": free}
                for name, backend in backends.items():
                    warm(backend, warm_configs, out / f"warm_{name}")
                rounds: dict[str, list] = {name: [] for name in backends}
                order = (list(backends) + list(backends)[::-1]) * args.rounds
                for k, name in enumerate(order):
                    rounds[name].append(timed(backends[name], configs, out / f"{name}_{k}"))
                for name, backend in backends.items():
                    settings[name] = summary(name.replace("local2", "local 2").replace(
                        "ray2", "ray 2").replace("_default_threads", ", default threads"),
                        rounds[name], backend)
            startup = {"ray": time_to_first_step(lambda: RayBackend(workers=1), start_config,
                                                 out / "start_ray")}
        finally:
            ray.shutdown()
        startup["local_pool"] = time_to_first_step(
            lambda: LocalBackend(1, processes=True), start_config, out / "start_local")
    report.update({"settings": settings, "ray_overhead": overhead, "startup": startup,
                   "load_end": load()})
    local2, ray2 = settings["local2"], settings["ray2"]
    ratios = {"ray2_over_local2_episodes": ray2["episodes_per_min"] / local2["episodes_per_min"],
              "ray2_over_local2_replays": ray2["replays_per_min"] / local2["replays_per_min"],
              "local2_over_local1_episodes":
                  local2["episodes_per_min"] / settings["local1"]["episodes_per_min"],
              "ray2_over_ray1_episodes":
                  ray2["episodes_per_min"] / settings["ray1"]["episodes_per_min"],
              "local2_one_thread_over_default_threads_episodes":
                  local2["episodes_per_min"] / settings["local2_default_threads"]["episodes_per_min"]}
    report["ratios"] = ratios
    report["targets"] = {
        "ray_within_10pct_at_2_workers": min(ratios["ray2_over_local2_episodes"],
                                             ratios["ray2_over_local2_replays"]) >= 0.9,
        "second_episode_2x_faster_to_start": startup["ray"]["first_over_second"] >= 2.0}
    print(f"ray start-up {ray_start:.1f} s; actors warm: 1 in {overhead['actors1_warm_s']:.1f} s, "
          f"2 in {overhead['actors2_warm_s']:.1f} s; task latency ray "
          f"{1000 * ray2['task_latency_s']:.1f} ms vs local pool {1000 * local2['task_latency_s']:.1f} ms")
    print(f"ray/local at 2 workers: episodes {ratios['ray2_over_local2_episodes']:.2f}x, "
          f"replays {ratios['ray2_over_local2_replays']:.2f}x (target >= 0.90)")
    for name, s in startup.items():
        print(f"time to first step, {name}: first episode {s['first_s']:.1f} s, second "
              f"{s['second_s']:.1f} s: {s['first_over_second']:.1f}x (target >= 2)")
    print(f"load average (1 min): start {report['load_start']}, end {report['load_end']} "
          f"on {report['cpus']} cores")
    results = HERE / "results"
    results.mkdir(exist_ok=True)
    (results / "scaling_bench.json").write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
