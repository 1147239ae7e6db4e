"""Where a recording came from: the parent of a branch or a counterfactual, and recording ids.

A branch (``objcomp-replay branch``) or a counterfactual recording is derived from another
recording at a step. Without a record of that, ``diff`` cannot tell a branch's missing prefix from
a divergence, and a folder of branches cannot be traced back. The parent is written

- into the MCAP as a metadata record named ``objcomp_lineage`` (string map, written when the file
  is opened, before the first chunk, so even a recording cut off after its first step keeps it);
- into the .rrd as a recording property ``lineage`` (``rr.AnyValues``) shown by the viewer.

Recording ids are deterministic (uuid5 of the config and the lineage): the same episode gives the
same id, and a branch never shares its parent's id even when it runs the parent's method with the
parent's seed (run 0 of a branch), so the viewer never merges the two.
"""

from __future__ import annotations

import json
import uuid
from dataclasses import asdict, dataclass
from pathlib import Path

from mcap.records import Chunk, Message, Metadata
from mcap.stream_reader import StreamReader

from objcomp_replay import types as T

LINEAGE_METADATA = "objcomp_lineage"
KINDS = ("branch", "counterfactual")


@dataclass(frozen=True)
class Lineage:
    """The parent of a derived recording.

    ``kind``: "branch" (a new episode restarted from the parent's simulator state before
    ``parent_step``) or "counterfactual" (other methods' choices on the parent's recorded steps,
    from ``parent_step`` on). ``parent_recording_id`` is the parent's :func:`recording_id`.
    """

    kind: str
    parent_recording_id: str
    parent_file: str
    parent_step: int
    parent_method: str = ""

    def metadata(self) -> dict[str, str]:
        """The MCAP metadata record's string map."""
        return {k: str(v) for k, v in asdict(self).items()}

    @classmethod
    def from_metadata(cls, data: dict[str, str]) -> Lineage:
        return cls(kind=data.get("kind", ""), parent_recording_id=data.get("parent_recording_id", ""),
                   parent_file=data.get("parent_file", ""),
                   parent_step=int(data.get("parent_step", "0") or 0),
                   parent_method=data.get("parent_method", ""))

    def describe(self) -> str:
        what = "branch of" if self.kind == "branch" else f"{self.kind} of"
        method = f" ({self.parent_method})" if self.parent_method else ""
        return (f"{what} {self.parent_file}{method} at step {self.parent_step}, "
                f"parent recording id {self.parent_recording_id}")


def recording_id(config: T.EpisodeConfig, lineage: Lineage | None = None) -> str:
    """Deterministic id of the recording of ``config`` (and of its lineage, for derived ones)."""
    key = [config.task, config.method, config.suite, config.scene_index, config.seed,
           config.software_version]
    if lineage is not None:
        key.append(lineage.metadata())
    return str(uuid.uuid5(uuid.NAMESPACE_URL, f"objcomp-replay/{json.dumps(key, sort_keys=True)}"))


def read_lineage(path: str | Path) -> Lineage | None:
    """The lineage record of an episode MCAP, or None for an original episode.

    Reads records only up to the first chunk or message (the recorder writes metadata before any),
    so it costs a few hundred bytes and works on files cut off later.
    """
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=True).records:
                if isinstance(record, Metadata) and record.name == LINEAGE_METADATA:
                    return Lineage.from_metadata(dict(record.metadata))
                if isinstance(record, (Chunk, Message)):
                    return None
        except Exception:  # noqa: BLE001 - damage is the reader's to report, not lineage's
            return None
    return None
