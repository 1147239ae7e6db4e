"""Counterfactual decisions: what every method would have chosen on the belief a recording held.

The paper's comparison "we ran one method and at the same time output the decisions which the
other method would have made", made routine and offline. Each method decides on the recorded
belief (or one re-sampled with other MCMC settings) with the decide seed the live loop derives
for that step, so the executed method's row reproduces the executed action exactly.

Actions are compared by *what they grasp* (the hypothesis's patch set and the destination), not by
hypothesis index, because a re-sampled belief numbers its hypotheses differently.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any
from pathlib import Path

import numpy as np
import pandas as pd

from objcomp_replay.errors import InputError, RecordingError
from objcomp_replay.seeding import stage_seed
from objcomp_replay.methods import SharedTables
from objcomp_replay.methods import get as get_method
from objcomp_replay.types import (Action, Belief, Decision, EpisodeConfig, StepRecord,
                                  Workspace)

TABLE_COLUMNS = ("episode", "task", "executed_method", "step", "method", "action", "action_key",
                 "kind", "target", "target_patches", "destination", "value", "stop", "agrees",
                 "executed_action", "executed_key", "value_of_executed", "n_candidates",
                 "candidates", "values", "belief_source", "n_compositions", "decide_s",
                 "executed_reward")


def action_key(action: Action, belief: Belief) -> str:
    """What an action does, independent of hypothesis numbering: ``grasp 1,4 -> red_box``."""
    if action.kind == "stop":
        return "stop"
    patches = ",".join(str(p) for p in belief.hypotheses[action.target])
    return f"{action.kind} {patches} -> {action.destination}"


@dataclass
class BeliefSource:
    """Where the belief a method decides on comes from, cached per hallucination need and step."""

    record: StepRecord
    config: EpisodeConfig
    workspace: Workspace
    resample: dict[str, Any] | None = None  # MCMC params to re-sample with; None: the recorded belief
    _cache: dict[bool, Belief] = field(default_factory=dict, repr=False)

    def get(self, method: str) -> tuple[Belief, str]:
        hallucinate = get_method(method).hallucinates
        recorded = self.record.belief
        if self.resample is None and (not hallucinate or recorded.hidden_prob is not None):
            return recorded, "recorded"
        if hallucinate not in self._cache:
            self._cache[hallucinate] = self._estimate(hallucinate)
        source = "resampled" if self.resample is not None else "recomputed-hallucination"
        return self._cache[hallucinate], source

    def _estimate(self, hallucinate: bool) -> Belief:
        from objcomp_replay.belief import MCMCParams
        from objcomp_replay.episode.step import estimate_step_belief, planner_config

        params = dict(self.config.mcmc or {})
        params.update(self.resample or {})
        seed = self.record.seeds.get("belief", stage_seed(self.config.seed, self.record.step,
                                                          "belief"))
        return estimate_step_belief(self.record.percept, self.record.history,
                                    hallucinate=hallucinate, workspace=self.workspace,
                                    params=MCMCParams(**params), seed=seed,
                                    success=planner_config(self.config).success())


def decide_counterfactual(method: str, belief: Belief, record: StepRecord, config: EpisodeConfig,
                          shared: SharedTables | None = None) -> tuple[Decision, float]:
    """One method's decision at a recorded step, with the live loop's decide seed and planner
    (``shared``: the step's tables, built once for all its methods)."""
    from objcomp_replay.episode.step import decide_step

    seed = stage_seed(config.seed, record.step, "decide")
    t = time.perf_counter()
    decision = decide_step(method, belief, record.percept, record.history, config, seed,
                           shared=shared)
    return decision, time.perf_counter() - t


def step_rows(record: StepRecord, config: EpisodeConfig, methods: Sequence[str], *,
              episode: str = "", resample: dict[str, Any] | None = None,
              workspace: Workspace | None = None,
              pair_model: Path | None = None,
              reuse_executed: bool = False) -> list[dict[str, object]]:
    """The table rows of one recorded step: one per method.

    ``reuse_executed``: the executed method's row takes the recorded decision instead of deciding
    again, for recordings this very code has just made (``reproduce``'s physics experiments):
    deciding again with the same inputs and seed gives the identical decision (``verify`` holds
    every recording to that), so re-deciding only re-checks the recording, at the cost of one
    decision per step. Off by default: a recording from other code may decide differently now,
    and the counterfactual of such a recording is today's code's decision. Its ``decide_s`` is
    the recorded decide stage's.

    ``pair_model`` (with ``resample``): the recorded frame is perceived again with that model,
    and the belief re-sampled from its pair probabilities (the segmentation, and so the patch
    numbering the actions are compared by, is the same: only the pair scores change).
    """
    from objcomp_replay.replay.verify import recorded_workspace

    if pair_model is not None:
        from dataclasses import replace

        from objcomp_replay.episode.pair_model_choice import perception_config_for
        from objcomp_replay.perception import perceive

        if resample is None:
            raise InputError("--pair-model re-perceives the frame for a re-sampled belief: "
                             "it needs --resample-belief")
        f = record.frame
        record = replace(record, percept=perceive(f.rgb, f.depth, f.K, f.T_world_camera,
                                                  perception_config_for(pair_model)))

    source = BeliefSource(record, config, workspace or recorded_workspace(config, record),
                          resample)
    executed = record.decision
    executed_key = action_key(executed.action, record.belief)
    reward = record.outcome.reward if record.outcome is not None else float("nan")
    rows = []
    reusable = reuse_executed and resample is None and pair_model is None
    shared = SharedTables()  # one table per belief for every method of this step
    for method in methods:
        belief, origin = source.get(method)
        if reusable and method == config.method and origin == "recorded":
            decision, seconds = executed, float(record.timings.get("decide", float("nan")))
        else:
            decision, seconds = decide_counterfactual(method, belief, record, config, shared)
        keys = [action_key(a, belief) for a in decision.candidates]
        key = action_key(decision.action, belief)
        values = np.asarray(decision.values, dtype=np.float64)
        of_executed = (float(values[keys.index(executed_key)]) if executed_key in keys
                       else float("nan"))
        a = decision.action
        rows.append({
            "episode": episode, "task": config.task, "executed_method": config.method,
            "step": int(record.step), "method": method, "action": a.label, "action_key": key,
            "kind": a.kind, "target": int(a.target),
            "target_patches": key.split(" ")[1] if a.kind != "stop" else "",
            "destination": a.destination, "value": float(decision.value),
            "stop": bool(decision.stop), "agrees": key == executed_key,
            "executed_action": executed.action.label, "executed_key": executed_key,
            "value_of_executed": of_executed, "n_candidates": len(keys),
            "candidates": json.dumps([c.label for c in decision.candidates]),
            "values": json.dumps(values.tolist()), "belief_source": origin,
            "n_compositions": int(belief.labels.shape[0]), "decide_s": seconds,
            "executed_reward": float(reward)})
    return rows


@dataclass
class CounterfactualResult:
    table: pd.DataFrame
    config: EpisodeConfig
    steps: int
    read_error: RecordingError | None = None


def counterfactual_episode(path: str | Path, methods: Sequence[str], *,
                           resample: dict[str, Any] | None = None, workspace: Workspace | None = None,
                           on_step: Callable[[StepRecord, list[dict[str, object]]], None] | None = None,
                           pair_model: Path | None = None,
                           reuse_executed: bool = False) -> CounterfactualResult:
    """Every complete step of a recording, every method: the counterfactual table
    (``reuse_executed``: see ``step_rows``).

    A cut or corrupt tail leaves the complete steps in the table and the reader's error in
    ``read_error`` (the caller decides whether that is fatal).
    """
    from objcomp_replay.replay.reader import EpisodeReader

    path = Path(path)
    reader = EpisodeReader(path)
    config = reader.config
    episode = path.stem
    rows: list[dict[str, object]] = []
    steps = 0
    read_error: RecordingError | None = None
    try:
        for record in reader.steps():
            step = step_rows(record, config, methods, episode=episode, resample=resample,
                             workspace=workspace, pair_model=pair_model,
                             reuse_executed=reuse_executed)
            rows.extend(step)
            steps += 1
            if on_step is not None:
                on_step(record, step)
    except RecordingError as exc:
        read_error = exc
    if read_error is None and reader.truncated:
        read_error = reader.incomplete_error(f"{steps} complete step(s) in the table")
    table = pd.DataFrame(rows, columns=list(TABLE_COLUMNS))
    return CounterfactualResult(table=table, config=config, steps=steps, read_error=read_error)


def write_table(table: pd.DataFrame, path: str | Path) -> Path:
    """Parquet or CSV by suffix (anything else is refused before any work is lost)."""
    path = Path(path)
    check_table_path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".parquet":
        table.to_parquet(path, index=False)
    else:
        table.to_csv(path, index=False)
    return path


def check_table_path(path: Path) -> None:
    if Path(path).suffix not in (".parquet", ".csv"):
        raise InputError(f"--out {path}: the table must end in .parquet or .csv")


def mcmc_overrides(**given: object) -> dict[str, Any] | None:
    """The MCMC fields a user set (None values dropped), validated against MCMCParams."""
    from objcomp_replay.belief import MCMCParams

    chosen: dict[str, Any] = {k: v for k, v in given.items() if v is not None}
    known = set(asdict(MCMCParams()))
    unknown = sorted(set(chosen) - known)
    if unknown:
        raise InputError(f"unknown MCMC parameter(s) {', '.join(unknown)}")
    replace(MCMCParams(), **chosen)  # type check by construction
    return chosen
