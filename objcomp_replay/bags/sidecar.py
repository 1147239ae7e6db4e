"""The outcomes sidecar: what a real robot did at which frame, in a file next to the bag.

ROS bags of real sessions rarely carry the robot's grasp decisions in any standard message, so the
user writes them down in a small JSON or CSV file (format in ``docs/sidecar.md``): one row per
executed grasp with the frame it was decided on (step index or time stamp), the grasp pose in the
world frame, whether it succeeded and what moved. The importer turns each row into the step's
Outcome and a GraspRecord of the history that later beliefs are conditioned on.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from objcomp_replay.errors import InputError
from objcomp_replay.types import DESTINATIONS, Grasp

SIDECAR_FORMAT = "objcomp-outcomes"
SIDECAR_VERSION = 1
MOVED_AUTO = "auto"
CSV_COLUMNS = ("step", "stamp", "x", "y", "z", "yaw", "opening", "success", "destination",
               "moved", "reward", "top_z")
_TRUE = {"1", "true", "yes", "y", "t"}
_FALSE = {"0", "false", "no", "n", "f"}


@dataclass(frozen=True)
class SidecarGrasp:
    """One executed grasp of a real session, as the user recorded it."""

    row: int  # 1-based row (CSV line or JSON list position) for error messages
    step: int | None  # the frame (episode step) the grasp was decided on
    stamp: float | None  # ... or its colour time stamp in seconds
    position: np.ndarray  # (3,) world-frame grasp centre at the closing height
    yaw: float  # closing direction about world z, radians
    opening: float  # finger distance, metres
    success: bool
    destination: str = "off_table"
    moved: str | np.ndarray | None = MOVED_AUTO  # "auto", (k, 2) pixels (u, v) on what moved, None
    reward: float | None = None  # None: 1 for a success moved off the table, else 0
    top_z: float | None = None  # where the approach started; None: the grasp height
    source: str = "sidecar"  # file name, for error messages

    @property
    def where(self) -> str:
        return f"{self.source} row {self.row}"

    def grasp(self) -> Grasp:
        """The grasp as the planner's dataclass; contacts at +-opening/2 along the closing line."""
        direction = np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])
        half = 0.5 * self.opening * direction
        return Grasp(position=self.position.copy(), yaw=float(self.yaw), opening=float(self.opening),
                     contacts=np.stack([self.position - half, self.position + half]),
                     top_z=float(self.position[2] if self.top_z is None else self.top_z))

    def outcome_reward(self) -> float:
        if self.reward is not None:
            return float(self.reward)
        return 1.0 if self.success and self.destination == "off_table" else 0.0


def _where(path: Path, row: int) -> str:
    return f"{path.name} row {row}"


def _number(value: Any, name: str, where: str, *, optional: bool = False) -> float | None:
    if value is None or (isinstance(value, str) and not value.strip()):
        if optional:
            return None
        raise InputError(f"{where}: '{name}' is missing")
    if isinstance(value, bool):
        raise InputError(f"{where}: '{name}' must be a number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{where}: '{name}' must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise InputError(f"{where}: '{name}' must be finite, got {value!r}")
    return out


def _flag(value: Any, where: str) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise InputError(f"{where}: 'success' must be true or false, got {value!r}")


def _moved(value: Any, where: str) -> str | np.ndarray | None:
    """'auto' (depth change to the next frame), None/'' / 'none' (nothing known), or pixels."""
    if value is None:
        return None
    if isinstance(value, str):
        text = value.strip()
        if text.lower() == MOVED_AUTO:
            return MOVED_AUTO
        if not text or text.lower() == "none":
            return None
        try:  # CSV: "u v; u v"
            value = [[float(c) for c in part.split()] for part in text.split(";") if part.strip()]
        except ValueError:
            raise InputError(f"{where}: 'moved' must be 'auto', 'none' or pixels 'u v; u v', "
                             f"got {text!r}") from None
    try:
        px = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}: 'moved' must be 'auto', null or a list of [u, v]") from None
    if px.ndim != 2 or px.shape[1] != 2 or px.shape[0] == 0 or not np.all(np.isfinite(px)):
        raise InputError(f"{where}: 'moved' pixels must be a non-empty list of [u, v] pairs")
    return np.rint(px).astype(np.int64)


def _parse_row(raw: dict[str, Any], row: int, path: Path) -> SidecarGrasp:
    where = _where(path, row)
    unknown = set(raw) - {"step", "stamp", "position", "x", "y", "z", "yaw", "opening", "success",
                          "destination", "moved", "reward", "top_z"}
    if unknown:
        raise InputError(f"{where}: unknown field(s) {', '.join(sorted(unknown))}")
    step = _number(raw.get("step"), "step", where, optional=True)
    stamp = _number(raw.get("stamp"), "stamp", where, optional=True)
    if step is None and stamp is None:
        raise InputError(f"{where}: give the frame as 'step' or 'stamp' (or both)")
    if step is not None and (step < 0 or step != int(step)):
        raise InputError(f"{where}: 'step' must be a whole number >= 0, got {raw.get('step')!r}")
    if "position" in raw:
        pos = raw["position"]
        if not isinstance(pos, (list, tuple)) or len(pos) != 3:
            raise InputError(f"{where}: 'position' must be [x, y, z]")
        xyz = [_number(v, "position", where) for v in pos]
    else:
        xyz = [_number(raw.get(k), k, where) for k in ("x", "y", "z")]
    opening = _number(raw.get("opening"), "opening", where)
    if opening <= 0:
        raise InputError(f"{where}: 'opening' must be positive metres, got {opening}")
    destination = str(raw.get("destination") or "off_table").strip()
    if destination not in DESTINATIONS:
        raise InputError(f"{where}: 'destination' must be one of {', '.join(DESTINATIONS)}, "
                         f"got {destination!r}")
    if "success" not in raw or raw["success"] in (None, ""):
        raise InputError(f"{where}: 'success' is missing")
    return SidecarGrasp(
        row=row, step=None if step is None else int(step), stamp=stamp,
        position=np.asarray(xyz, dtype=np.float64), yaw=_number(raw.get("yaw"), "yaw", where),
        opening=opening, success=_flag(raw["success"], where), destination=destination,
        moved=_moved(raw.get("moved", MOVED_AUTO), where),
        reward=_number(raw.get("reward"), "reward", where, optional=True),
        top_z=_number(raw.get("top_z"), "top_z", where, optional=True), source=path.name)


def load_sidecar(path: Path | str) -> list[SidecarGrasp]:
    """Parse a ``.json`` or ``.csv`` outcomes sidecar; every bad row is an InputError naming it."""
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(f"outcomes sidecar {path} is a folder")
    if not path.is_file():
        raise FileNotFoundError(f"outcomes sidecar not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".json":
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"{path.name}: not valid JSON ({exc})") from None
        if isinstance(data, dict):
            if data.get("format", SIDECAR_FORMAT) != SIDECAR_FORMAT:
                raise InputError(f"{path.name}: format is {data.get('format')!r}, "
                                 f"expected {SIDECAR_FORMAT!r}")
            if str(data.get("version", SIDECAR_VERSION)) != str(SIDECAR_VERSION):
                raise InputError(f"{path.name}: sidecar version {data.get('version')} is not "
                                 f"supported (this toolkit reads version {SIDECAR_VERSION})")
            rows = data.get("grasps")
        else:
            rows = data
        if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
            raise InputError(f"{path.name}: expected a list of grasp objects under 'grasps'")
        return [_parse_row(r, i + 1, path) for i, r in enumerate(rows)]
    if suffix == ".csv":
        try:
            return _csv_rows(path)
        except UnicodeDecodeError as exc:
            raise InputError(f"{path.name}: not a UTF-8 text CSV ({exc})") from None
    raise InputError(f"{path.name}: outcomes sidecar must be .json or .csv")


def _csv_rows(path: Path) -> list[SidecarGrasp]:
    """The rows of a CSV sidecar (UnicodeDecodeError for a binary file: the caller names it)."""
    with path.open(newline="", encoding="utf-8") as fh:
        reader = csv.DictReader(fh)
        if reader.fieldnames is None:
            raise InputError(f"{path.name}: empty CSV (expected a header with "
                             f"{', '.join(CSV_COLUMNS)})")
        rows = []
        for i, r in enumerate(reader):
            if None in r:
                raise InputError(f"{_where(path, i + 1)}: more values than header columns")
            rows.append(_parse_row({k.strip(): v for k, v in r.items() if k}, i + 1, path))
        return rows


def assign_steps(grasps: list[SidecarGrasp], frame_stamps: np.ndarray, *, tolerance_s: float,
                 ) -> dict[int, SidecarGrasp]:
    """Map every sidecar row to the step (frame index) it was decided on.

    A stamp picks the frame with the nearest colour stamp within the tolerance; a row with both
    step and stamp must agree; one step can have at most one executed grasp.
    """
    stamps = np.asarray(frame_stamps, dtype=np.float64)
    out: dict[int, SidecarGrasp] = {}
    for g in grasps:
        where = g.where
        step = g.step
        if g.stamp is not None:
            if stamps.size == 0:
                raise InputError(f"{where}: there are no frames to match stamp {g.stamp}")
            nearest = int(np.argmin(np.abs(stamps - g.stamp)))
            if abs(stamps[nearest] - g.stamp) > tolerance_s:
                raise InputError(f"{where}: no frame within {tolerance_s * 1000:.0f} ms of stamp "
                                 f"{g.stamp:.3f} s (nearest {stamps[nearest]:.3f} s)")
            if step is not None and step != nearest:
                raise InputError(f"{where}: step {step} and stamp {g.stamp:.3f} s (frame "
                                 f"{nearest}) disagree")
            step = nearest
        if step >= stamps.size:
            raise InputError(f"{where}: step {step} is beyond the {stamps.size} paired frame(s)")
        if step in out:
            raise InputError(f"{where}: step {step} already has a grasp (row {out[step].row})")
        out[step] = g
    return dict(sorted(out.items()))
