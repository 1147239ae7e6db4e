"""A text view of one recorded step's counterfactual: what each method would have done there.

``objcomp-replay counterfactual EPISODE.mcap --step K`` prints, for step K, the executed action,
then per method the action it would take on that step's belief, its value, whether it would
stop and agree with the executed action, and its best candidate actions with their values, so a
question about one step needs no table and no notebook.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from objcomp_replay.errors import InputError, RecordingError
from objcomp_replay.types import EpisodeConfig, StepRecord


def read_step(path: Path, step: int) -> tuple[StepRecord, EpisodeConfig]:
    """The record of ``step`` and the episode config; the reader's damage if it is lost."""
    from objcomp_replay.replay.reader import EpisodeReader

    reader = EpisodeReader(path)
    seen: list[int] = []
    try:
        for record in reader.steps():
            if record.step == step:
                return record, reader.config
            seen.append(record.step)
    except RecordingError:
        pass  # named below with the reader's own words
    have = f"{min(seen)}..{max(seen)}" if seen else "none"
    if reader.truncated:
        raise RecordingError(f"{path}: step {step} cannot be read, the recording is incomplete: "
                             f"{reader.cut_reason} (readable steps: {have})")
    raise InputError(f"--step {step}: no such step in {path} (steps {have})")


def _yes(flag: object) -> str:
    return "yes" if bool(flag) else "no"


def step_text(record: StepRecord, rows: Sequence[dict[str, object]], *, top: int = 3,
              episode: str = "") -> list[str]:
    """The lines of the view (``rows``: ``replay.counterfactual.step_rows`` of the step)."""
    outcome = record.outcome
    reward = f"reward {outcome.reward:+.3f}" if outcome is not None else "no outcome"
    executed = rows[0]["executed_action"] if rows else record.decision.action.label
    lines = [f"step {record.step} of {episode or 'the recording'}: executed {executed} "
             f"(method {record.decision.method}, value {record.decision.value:+.3f}, {reward}); "
             f"{record.belief.labels.shape[0]} composition(s) in the belief",
             f"  {'method':<20} {'action':<28} {'value':>8}  stop  agrees  candidates"]
    for row in rows:
        lines.append(f"  {row['method']:<20} {str(row['action']):<28} {row['value']:>+8.3f}  "
                     f"{_yes(row['stop']):<4}  {_yes(row['agrees']):<6}  {row['n_candidates']}")
        labels = json.loads(str(row["candidates"]))
        values = json.loads(str(row["values"]))
        best = sorted(range(len(labels)), key=lambda i: (-values[i], i))[:top]
        shown = "; ".join(f"{labels[i]} {values[i]:+.3f}" for i in best)
        lines.append(f"  {'':<20}   top {len(best)}: {shown}")
    return lines
