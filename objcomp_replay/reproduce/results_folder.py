"""A run's committed results: ``results/<experiment>-seed<S>/``, and their recomputation.

Recordings are too large to commit (hundreds of MB per physics run), but every verdict of the
reproduction is a function of one table and one seed: the per-scene rewards of every method and
the report's ``--seed``, which seeds the bootstrap intervals and the permutation test. So a
results folder holds exactly

- ``episodes.csv``: one row per episode (reward, steps, counts, scene, seed, the subgroup flag,
  what produced it: commit, package versions, CPU);
- ``report.txt``: the report as the run printed it;
- ``results.json``: every number of the report, the command, the seed and the provenance;

a few hundred kB, and :func:`recompute` (``objcomp-replay compare FOLDER``) computes every
registered verdict again from ``episodes.csv`` alone and names each number that differs from
``results.json``. The folder name says the experiment, the cap when it is not the experiment's
own, and the seed: ``search-physics-seed0``, ``search-physics-cap12-seed0``.
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from objcomp_replay.errors import InputError

RESULTS_FILES = ("episodes.csv", "report.txt", "results.json")
EPISODES_CSV, REPORT_TXT, RESULTS_JSON = RESULTS_FILES
#: how far a recomputed float may be from the stored one (relative): the same numerics give the
#: same bits; numpy's and scipy's CPU-dispatched kernels may move the last digits on another CPU
RTOL = 1e-9


def folder_name(experiment: str, seed: int, max_steps: int | None = None) -> str:
    """``<experiment>-seed<S>``, or ``<experiment>-cap<N>-seed<S>`` for another cap."""
    from objcomp_replay.reproduce.experiments import EXPERIMENTS

    exp = EXPERIMENTS.get(experiment)
    if exp is None:
        raise InputError(f"unknown experiment {experiment!r}")
    cap = "" if max_steps in (None, exp.max_steps) else f"-cap{max_steps}"
    return f"{experiment}{cap}-seed{seed}"


def check_target(root: Path, name: str) -> Path:
    """The folder a run will export to; refused before any work when it already holds results
    (a committed result is never replaced by a later run's)."""
    target = Path(root) / name
    if target.exists() and (not target.is_dir() or any(target.iterdir())):
        raise InputError(f"--results: {target} already holds results; remove it or give another "
                         "--results folder")
    return target


def export(run_dir: Path, target: Path) -> Path:
    """Copy a run folder's three result files into ``target`` (recordings and plots stay)."""
    missing = [f for f in RESULTS_FILES if not (Path(run_dir) / f).is_file()]
    if missing:
        raise InputError(f"{run_dir} lacks {', '.join(missing)}: not a reproduce output folder")
    target.mkdir(parents=True, exist_ok=True)
    for name in RESULTS_FILES:
        shutil.copyfile(Path(run_dir) / name, target / name)
    return target


def is_results_folder(folder: Path) -> bool:
    """A results folder: ``episodes.csv`` and ``results.json`` and no recordings' table under it
    (a ``reproduce --out`` folder, recordings included, stays a folder `compare` reads whole)."""
    folder = Path(folder)
    return (folder.is_dir() and all((folder / f).is_file() for f in (EPISODES_CSV, RESULTS_JSON))
            and next(folder.rglob("episodes.parquet"), None) is None)


# ------------------------------------------------------------------------------ recomputation

@dataclass
class Recomputation:
    """Every registered number of a results folder, computed again from its ``episodes.csv``."""

    folder: Path
    experiment: str
    seed: int
    table: pd.DataFrame
    summary: pd.DataFrame  # per method: episodes, mean reward with CI, sd, decisions, moves
    verdicts: pd.DataFrame  # the registered hypotheses with their verdicts
    counts: pd.DataFrame  # per method: totals of successes, failures, occluders, ...
    friedman: pd.DataFrame
    interaction: dict[str, Any]  # the registered subgroup test ({} where it does not apply)
    contrasts: pd.DataFrame  # every paired contrast of the run (registered or not)
    stored: dict[str, Any]  # results.json as written by the run
    compared: int = 0  # numbers and labels compared with results.json
    mismatches: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.mismatches

    def verdict_line(self) -> str:
        if self.ok:
            return (f"{self.folder}: recomputed from {EPISODES_CSV}: all {self.compared} numbers "
                    f"and verdicts equal {RESULTS_JSON}")
        return (f"{self.folder}: recomputed from {EPISODES_CSV}: {len(self.mismatches)} of "
                f"{self.compared} differ from {RESULTS_JSON}; first: {self.mismatches[0]}")


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable results.json ({exc})") from None
    if not isinstance(data, dict) or "experiment" not in data:
        raise InputError(f"{path}: not a reproduce results.json (no experiment)")
    return data


def load(folder: Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """``episodes.csv`` and ``results.json`` of a results folder (InputError naming a bad file)."""
    folder = Path(folder)
    if not is_results_folder(folder):
        raise InputError(f"{folder}: not a results folder (needs {EPISODES_CSV} and {RESULTS_JSON}, "
                         "no recordings)")
    stored = _read_json(folder / RESULTS_JSON)
    try:
        table = pd.read_csv(folder / EPISODES_CSV)
    except (OSError, ValueError) as exc:
        raise InputError(f"{folder / EPISODES_CSV}: not a readable table ({exc})") from None
    missing = [c for c in ("task", "method", "reward", "scene") if c not in table.columns]
    if missing:
        raise InputError(f"{folder / EPISODES_CSV}: lacks column(s) {', '.join(missing)}")
    return table, stored


def stored_seed(stored: dict[str, Any]) -> int:
    """The report's seed: the run's ``--seed`` (the paired analysis records it too)."""
    seed = stored.get("seed", (stored.get("paired") or {}).get("seed"))
    if seed is None:
        raise InputError("results.json records no seed: its intervals cannot be recomputed")
    return int(seed)


def recompute(folder: Path) -> Recomputation:
    """Every registered verdict and its numbers from ``episodes.csv``, checked against
    ``results.json`` (floats within ``RTOL``, labels and counts exactly)."""
    from analyzers.paired import paired_analysis
    from analyzers.rewards import reward_summary
    from objcomp_replay.reproduce.registration import subgroup_interaction, verdict_table
    from objcomp_replay.reproduce.report import counts_by_method

    folder = Path(folder)
    table, stored = load(folder)
    experiment, seed = str(stored["experiment"]), stored_seed(stored)
    tasks = table["task"].unique()
    if len(tasks) != 1:
        raise InputError(f"{folder / EPISODES_CSV}: holds {len(tasks)} tasks; a results folder is "
                         "one experiment")
    task = str(tasks[0])
    paired = paired_analysis(table, seed=seed)
    inter = subgroup_interaction(table, task, seed=seed)
    rec = Recomputation(folder=folder, experiment=experiment, seed=seed, table=table,
                        summary=reward_summary(table),
                        verdicts=verdict_table(paired, experiment, task),
                        counts=counts_by_method(table), friedman=paired.friedman_table(),
                        interaction=inter.__dict__ if inter is not None else {},
                        contrasts=paired.contrast_table(), stored=stored)
    _check(rec, "verdicts", rec.verdicts.to_dict(orient="records"), stored.get("verdicts"),
           key="hypothesis")
    _check(rec, "summary", rec.summary.to_dict(orient="records"), stored.get("summary"),
           key="method")
    _check(rec, "counts", rec.counts.to_dict(orient="records"), stored.get("counts"), key="method")
    _check(rec, "paired contrasts", rec.contrasts.to_dict(orient="records"),
           (stored.get("paired") or {}).get("contrasts"), key=("greater", "less"))
    _check(rec, "friedman", rec.friedman.to_dict(orient="records"),
           (stored.get("paired") or {}).get("friedman"), key="task")
    _check(rec, "subgroup interaction", [rec.interaction] if rec.interaction else [],
           [stored["subgroup_interaction"]] if stored.get("subgroup_interaction") else [],
           key="subgroup")
    return rec


def _key(row: dict[str, Any], key: str | tuple[str, ...]) -> str:
    return "/".join(str(row.get(k)) for k in ((key,) if isinstance(key, str) else key))


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str):
        return str(a) == str(b)
    try:
        fa, fb = float(a), float(b)
    except (TypeError, ValueError):
        return str(a) == str(b)
    if math.isnan(fa) or math.isnan(fb):
        return math.isnan(fa) and math.isnan(fb)
    return math.isclose(fa, fb, rel_tol=RTOL, abs_tol=1e-12)


def _check(rec: Recomputation, what: str, new: list[dict[str, Any]], old: Any,
           key: str | tuple[str, ...]) -> None:
    """Every field of every stored row against its recomputation (rows matched by ``key``)."""
    if old is None:
        rec.mismatches.append(f"{what}: not in {RESULTS_JSON}")
        return
    recomputed = {_key(r, key): r for r in new}
    stored = {_key(r, key): r for r in old}
    for name in sorted(set(recomputed) | set(stored)):
        if name not in stored or name not in recomputed:
            where = RESULTS_JSON if name not in stored else "the recomputation"
            rec.mismatches.append(f"{what} {name}: missing from {where}")
            continue
        for column, value in stored[name].items():
            rec.compared += 1
            if column not in recomputed[name]:
                rec.mismatches.append(f"{what} {name} {column}: not recomputed")
            elif not _same(recomputed[name][column], value):
                rec.mismatches.append(f"{what} {name} {column}: stored {value!r}, recomputed "
                                      f"{recomputed[name][column]!r}")


# ------------------------------------------------------------------------------ replication

SHOWN, NOT_SHOWN = "shown", "not shown"


def interaction_verdict(interaction: dict[str, Any]) -> str:
    """The registered subgroup test's verdict: shown only where its p is below alpha."""
    from analyzers.paired import ALPHA

    p = float(interaction.get("p_value", float("nan")))
    return SHOWN if not math.isnan(p) and p < ALPHA else NOT_SHOWN


def replication_table(recs: list[Recomputation]) -> pd.DataFrame:
    """Per registered finding: each seed's recomputed verdict side by side and the registered
    replication rule's label (``registration.replication``: replicated only where both
    registered seeds give the same verdict)."""
    from objcomp_replay.reproduce.registration import replication

    experiments = {r.experiment for r in recs}
    if len(experiments) != 1:
        raise InputError(f"replication compares one experiment's seeds; got {sorted(experiments)}")
    seeds = [r.seed for r in recs]
    if len(set(seeds)) != len(seeds):
        raise InputError(f"two results folders of the same seed ({seeds}): not a replication")
    by_finding: dict[str, dict[int, str]] = {}
    for r in recs:
        for row in r.verdicts.to_dict(orient="records"):
            by_finding.setdefault(f"{row['hypothesis']} {row['finding']}", {})[r.seed] = \
                str(row["verdict"])
        if r.interaction:
            by_finding.setdefault("registered subgroup interaction", {})[r.seed] = \
                interaction_verdict(r.interaction)
    rows = [{"finding": name, **{f"seed {s}": verdicts.get(s, "missing") for s in seeds},
             "replication": replication(verdicts)} for name, verdicts in by_finding.items()]
    return pd.DataFrame(rows)
