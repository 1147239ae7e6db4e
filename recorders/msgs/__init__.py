"""ROS 2 message definitions embedded in every recording, with their dependent ``MSG:`` blocks.

The project's own ``objcomp_msgs`` package sits next to verbatim copies of the few standard ROS 2
definitions it uses, so a recording can be written (and read by rosbags, Foxglove or Rerun) on a
machine without ROS: each MCAP schema must be the *full* text, dependencies included, exactly as
``ros2 bag record`` stores it.
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

MSG_ROOT = Path(__file__).resolve().parent
# layout of every objcomp_msgs message; bump on any change to a .msg file and keep reading the old.
# 1: first release; 2: GraspRecord points as float64 PointCloud2 instead of float64[].
SCHEMA_VERSION = 2
_SEPARATOR = "=" * 80
_FIELD = re.compile(r"^\s*([A-Za-z0-9_/]+)(\[[0-9<=]*\])?\s+([A-Za-z0-9_]+)")


def _split(datatype: str) -> tuple[str, str]:
    """``pkg/msg/Name`` or ``pkg/Name`` -> (pkg, Name)."""
    parts = datatype.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise KeyError(f"not a ROS 2 message type name: {datatype!r}")


@lru_cache(maxsize=None)
def _own_text(datatype: str) -> str:
    pkg, name = _split(datatype)
    path = MSG_ROOT / pkg / "msg" / f"{name}.msg"
    if not path.is_file():
        raise KeyError(f"no message definition for {datatype!r}")
    return path.read_text(encoding="utf-8")


def _dependencies(text: str, pkg: str) -> list[str]:
    """Complex field types of one definition, as ``pkg/Name``, in order of first use."""
    deps: list[str] = []
    for line in text.splitlines():
        line = line.split("#", 1)[0]
        m = _FIELD.match(line)
        if not m or "=" in line.split(m.group(3), 1)[-1][:2]:
            continue  # blank, comment or constant
        ftype = m.group(1)
        if ftype in _PRIMITIVES:
            continue
        full = ftype if "/" in ftype else f"{pkg}/{ftype}"
        if full not in deps:
            deps.append(full)
    return deps


_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
})


@lru_cache(maxsize=None)
def msgdef(datatype: str) -> str:
    """The full definition of ``datatype`` with every dependency once, depth first."""
    pkg, name = _split(datatype)
    main = _own_text(f"{pkg}/{name}")
    order: list[str] = []

    def visit(dep: str) -> None:
        if dep in order:
            return
        order.append(dep)
        dpkg, _ = _split(dep)
        for sub in _dependencies(_own_text(dep), dpkg):
            visit(sub)

    for dep in _dependencies(main, pkg):
        visit(dep)
    blocks = [main.rstrip("\n")]
    for dep in order:
        blocks.append(f"{_SEPARATOR}\nMSG: {dep}\n{_own_text(dep).rstrip(chr(10))}")
    return "\n".join(blocks) + "\n"
