"""The paper's three experiments end to end: which suite, which methods, which protocol.

- ``clearing`` (paper §6.2, physics): closed-loop pybullet episodes of Best segmentation and
  Maximum utility on ``clearing-v2``, at most 6 moves, reward 1 per successful move that takes an
  object off the table; the other method's decisions recorded counterfactually at every step (the
  paper's "would have finished early" counts).
- ``search-physics`` (paper §6.3.2 in simulation): closed-loop pybullet episodes of all four
  methods on ``search-v2``.
- ``search-model`` (paper §6.3.1): from each recorded initial scene, every method rolls out in the
  POMDP's own dynamics and observation model (``reproduce.model_rollout``). Works on any recorded
  episodes (``recordings``); without them it first records the initial scenes of the suite.

Every run is a function of (experiment, scenes, seed, runs): episode seeds are ``seed + scene +
RUN_SEED_STRIDE * run`` as ``simulate`` derives them, and the model rollouts derive theirs from
(seed, scene, run), so the integrator can re-run the numbers exactly.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from objcomp_replay.episode_rows import Tally, episode_row
from objcomp_replay.errors import InputError
from objcomp_replay.execution import Backend, Job

RUN_SEED_STRIDE = 100_000  # run r of scene i uses episode seed S + i + r * RUN_SEED_STRIDE
#: search episodes: the paper gives no cap for search; 8 moves clear the 2-3 occluders and 2-4
#: targets of a search-v2 scene with a few failures to spare (the runner's default). The cap
#: binds for the POMDP methods, so 12 and 16 are a registered secondary analysis
#: (``reproduce --max-steps``, ``reproduce.registration.SEARCH_CAPS``)
SEARCH_MAX_STEPS = 8
CLEARING_MAX_STEPS = 6  # the paper: "a maximum of six moves per scene"


@dataclass(frozen=True)
class Experiment:
    name: str
    task: str
    suite: str
    methods: tuple[str, ...] | None  # None: the paper's methods (the registry's built-ins)
    kind: str  # "physics" | "model"
    max_steps: int

    def method_names(self) -> tuple[str, ...]:
        """The methods the experiment runs, in order."""
        from objcomp_replay.methods import builtin_names

        return self.methods if self.methods is not None else tuple(builtin_names())


EXPERIMENTS: dict[str, Experiment] = {
    "clearing": Experiment("clearing", "clearing", "clearing-v2",
                           ("best-segmentation", "max-utility"), "physics", CLEARING_MAX_STEPS),
    "search-physics": Experiment("search-physics", "search", "search-v2", None,
                                 "physics", SEARCH_MAX_STEPS),
    "search-model": Experiment("search-model", "search", "search-v2", None, "model",
                               SEARCH_MAX_STEPS),
}


def episode_configs(exp: Experiment, scenes: range, seed: int, runs: int, methods=None,
                    max_steps: int | None = None, camera_noise: bool = False,
                    pair_model: Path | None = None) -> list:
    """``camera_noise``: Kinect depth and colour noise on the rendered frames (issue 23 item 6;
    the paper's experiments ran on a real sensor); ``pair_model``: perceive with this pair-model
    file instead of the simulated one (None keeps the default). Both are recorded in the config."""
    from objcomp_replay.sim.runner import make_config

    return [make_config(exp.task, m, i, seed + i + RUN_SEED_STRIDE * r, suite=exp.suite,
                        max_steps=max_steps or exp.max_steps, camera_noise=camera_noise,
                        pair_model=pair_model)
            for r in range(runs) for i in scenes for m in (methods or exp.method_names())]


def check_scenes(exp: Experiment, first: int, n: int) -> range:
    from objcomp_replay.sim import load_suite

    if n < 1:
        raise InputError(f"--scenes must be at least 1, got {n}")
    size = len(load_suite(exp.suite))
    if first < 0 or first + n > size:
        raise InputError(f"scenes {first}..{first + n - 1} are outside suite {exp.suite} "
                         f"(indices 0..{size - 1})")
    return range(first, first + n)


def phase(text: str, enabled: bool = True) -> None:
    """One line naming the phase that starts (stderr, beside the progress bars)."""
    if enabled:
        print(f"objcomp-replay reproduce: {text}", file=sys.stderr, flush=True)


def progress_bar(total: int, unit: str, enabled: bool
                 ) -> tuple[Callable[[int, int, Any, str], None] | None, Callable[[], None]]:
    """A ``map_recordings`` progress callback drawing a tqdm bar, and the function closing it."""
    if not enabled or total == 0:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=total, unit=unit, file=sys.stderr, dynamic_ncols=True)

    def update(done: int, _total: int, path: Any, _error: str) -> None:
        bar.update(done - bar.n)
        bar.set_postfix_str(f"last finished: {Path(path).name}")

    return update, bar.close


def run_physics(exp: Experiment, scenes: range, seed: int, runs: int, out: Path, *,
                workers: int = 1, agreement: bool = True, progress: bool = True,
                rrd: bool = False, max_steps: int | None = None, backend: Backend | None = None,
                camera_noise: bool = False, pair_model: Path | None = None
                ) -> tuple[pd.DataFrame, pd.DataFrame, list[tuple[str, str]]]:
    """Episodes of every method, then every method's decisions on every recorded step (on
    ``backend``; default: ``workers`` local processes). The table gains ``run`` (from the seed)."""
    from objcomp_replay.sim.batch import run_batch
    from objcomp_replay.replay.parallel import counterfactual_many

    rec = out / "episodes"
    phase("1/2: episodes of every method" if agreement else "episodes of every method", progress)
    result = run_batch(episode_configs(exp, scenes, seed, runs, max_steps=max_steps,
                                       camera_noise=camera_noise, pair_model=pair_model), rec,
                       workers=workers, rrd=rrd, progress=progress, backend=backend)
    table = result.table
    if not table.empty:
        table = table.assign(run=(table["seed"] - seed - table["scene"]) // RUN_SEED_STRIDE)
    cf = pd.DataFrame()
    if agreement and not table.empty:
        paths = [rec / m for m in table["mcap"]]
        phase("2/2: every method's decision at every recorded step (counterfactual)", progress)
        update, close = progress_bar(len(paths), "recording", progress)
        try:
            # the recordings were made by this code a moment ago: the executed method's
            # decisions are taken from them, not decided a second time
            cf, _ = counterfactual_many(paths, exp.method_names(), workers=workers,
                                        backend=backend, progress=update, reuse_executed=True)
        finally:
            close()
    return table, cf, result.errors


# ------------------------------------------------------------------------------ model experiment

def record_initial_scenes(exp: Experiment, scenes: range, seed: int, out: Path, *,
                          workers: int = 1, progress: bool = True,
                          backend: Backend | None = None, camera_noise: bool = False,
                          pair_model: Path | None = None) -> list[Path]:
    """One-move Best-segmentation recordings of the scenes: their first step is the initial scene
    (frame, ground truth, percept, belief) the model experiment starts from."""
    from objcomp_replay.sim.batch import run_batch

    phase("1/2: recording the initial scenes", progress)
    configs = episode_configs(exp, scenes, seed, 1, methods=("best-segmentation",), max_steps=1,
                              camera_noise=camera_noise, pair_model=pair_model)
    result = run_batch(configs, out, workers=workers, rrd=False, progress=progress,
                       backend=backend)
    if result.errors:
        raise InputError(f"recording initial scene {result.errors[0][0]} failed: {result.errors[0][1]}")
    return [out / m for m in result.table["mcap"]]


def model_rows(path: str, methods: tuple[str, ...], seed: int, runs: int,
               max_steps: int) -> list[dict]:
    """Every method's rollouts from one recording's first step (a worker's unit of work).

    A row is the episodes table's row (``episode_rows.episode_row``, the builder of ``simulate``'s
    and ``index``'s rows: same columns, same meaning; ``mcap`` and ``rrd`` are empty, a model
    episode has no recording of its own) followed by the model protocol's columns, ``recording``
    naming the recording it started from. Its provenance is this process's (the rollouts are
    this code's; the models that perceived the initial scene are the recording's).
    """
    from objcomp_replay import provenance
    from objcomp_replay.belief.hallucination import hallucinate
    from objcomp_replay.episode.step import step_workspace
    from objcomp_replay.planning.manipulation.config import PlannerConfig
    from objcomp_replay.replay.reader import EpisodeReader
    from objcomp_replay.reproduce.ground_truth import true_scene
    from objcomp_replay.reproduce.model_rollout import model_scene, rollout

    reader = EpisodeReader(path)
    config = reader.config
    record = next(iter(reader.steps()), None)
    if record is None:
        raise InputError(f"{path} holds no complete step")
    planner = PlannerConfig.from_record(config.planner or {})
    belief = record.belief
    if belief.hidden_prob is None:
        belief = hallucinate(belief, record.percept, step_workspace(config, record.percept))
    truth = true_scene(record, config, belief)
    scene = model_scene(record.percept, belief, config.task, planner, truth)
    recorded_models = (config.provenance or {}).get("models")
    config = replace(config, provenance=provenance.current(models=recorded_models))
    rows = []
    for run in range(runs):
        s = int(np.random.SeedSequence([seed, config.scene_index, run]).generate_state(1)[0] >> 1)
        for method in methods:
            r = rollout(scene, method, planner, s, max_steps)
            tally = Tally(reward=r.reward, steps=r.steps, successes=r.successes, failures=r.failures,
                          occluders_removed=r.occluders_removed)
            row = episode_row(f"{Path(path).stem}_model_{method}_r{run}",
                              replace(config, method=method, seed=s), tally,
                              stop_reason=r.stop_reason, mcap="")
            rows.append(row | {
                "recording": Path(path).name, "run": run,
                "moves": len(r.rewards),  # grasps executed; steps also counts a final stop
                "reveals": len(r.reveal_moves), "revealed_grasps": r.revealed_grasps,
                "filter_misses": r.filter_misses,
                "actions": " | ".join(r.actions), "truth_source": scene.truth_source,
                "truth_agreement": truth.agreement if truth else float("nan"),
                "hidden_in_truth": int(truth.hidden.sum()) if truth else -1,
                "hidden_red_in_truth": int((truth.hidden & truth.hidden_red).sum()) if truth else -1,
                "lost_hidden": truth.lost_hidden if truth else -1,
            })
    return rows


def run_model(exp: Experiment, paths: list[Path], seed: int, runs: int, *, workers: int = 1,
              max_steps: int | None = None, backend: Backend | None = None,
              progress: bool = False) -> pd.DataFrame:
    """Model rollouts of every method from every recording, one job per recording on
    ``backend`` (default: ``workers`` local processes); a failed recording is an InputError
    naming it, after the others ran."""
    from objcomp_replay.execution import LocalBackend, run_jobs

    steps = max_steps or exp.max_steps
    jobs = [Job(name=p.name, func=model_rows, inputs={"path": p},
                kwargs={"methods": exp.method_names(), "seed": seed, "runs": runs, "max_steps": steps})
            for p in sorted(paths)]
    phase("2/2: every method's rollouts in the POMDP from each initial scene", progress)
    if backend is None:
        with LocalBackend(workers) as local:
            results = run_jobs(local, jobs, unit="recording", progress=progress)
    else:
        results = run_jobs(backend, jobs, unit="recording", progress=progress)
    failed = [r for r in results if not r.ok]
    if failed:
        raise InputError(f"model rollouts from {failed[0].name} failed: {failed[0].error}")
    return pd.DataFrame([row for r in results for row in r.value])


def check_recordings(paths: list[Path]) -> list[str]:
    """Open every ``--recordings`` file before any rollout starts.

    A file that is no episode at all (not an MCAP, another program's MCAP, no complete step) is
    refused now, all of them named in one InputError, instead of failing a worker after the
    others have run. A damaged file whose first step is whole is usable (the rollouts start from
    that step alone): returned as one line per file, for the command to report.
    """
    from objcomp_replay.errors import RecordingError
    from objcomp_replay.replay.reader import EpisodeReader

    unreadable, damaged = [], []
    for path in paths:
        try:
            reader = EpisodeReader(path)
        except (RecordingError, OSError) as exc:
            unreadable.append(f"{path.name} ({_reason(exc, path)})")
            continue
        if reader.n_steps == 0:
            unreadable.append(f"{path.name} (no complete step"
                              + (f": {'; '.join(reader.problems)})" if reader.problems else ")"))
        elif reader.problems:
            damaged.append(f"{path.name}: {'; '.join(reader.problems)}; its first step was used")
    if unreadable:
        raise InputError(f"--recordings: {len(unreadable)} of {len(paths)} file(s) are not "
                         f"usable episode recordings: {', '.join(unreadable)}")
    return damaged


def _reason(exc: BaseException, path: Path) -> str:
    """An error's message without the path the caller already names."""
    text = " ".join(str(exc).split())
    for prefix in (f"{path}: ", f"{path} "):
        if text.startswith(prefix):
            return text[len(prefix):]
    return text
