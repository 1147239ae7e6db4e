"""A minimal in-tree PEP 517 build backend: builds this plugin's wheel from ``pyproject.toml``.

Why not setuptools or hatchling: this example must install from its folder with no build
dependency to fetch (``pip install --no-index --target DIR examples/largest_hypothesis_first`` in
a sealed test environment). The ``[project]`` table is standard, so your own plugin can use any
build backend instead: replace ``[build-system]`` and drop this file.

Wheel layout (PEP 427): the packages listed in ``[tool.plugin-build] packages``, and a
``<name>-<version>.dist-info`` with METADATA (core metadata 2.1), WHEEL, entry_points.txt and
RECORD (sha256 of every file).
"""

from __future__ import annotations

import base64
import hashlib
import re
import tomllib
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _project() -> tuple[dict, list[str]]:
    data = tomllib.loads((HERE / "pyproject.toml").read_text())
    return data["project"], list(data["tool"]["plugin-build"]["packages"])


def _dist(name: str) -> str:
    return re.sub(r"[-_.]+", "_", name).lower()


def _metadata(project: dict) -> str:
    lines = ["Metadata-Version: 2.1", f"Name: {project['name']}", f"Version: {project['version']}",
             f"Summary: {project.get('description', '')}"]
    if "requires-python" in project:
        lines.append(f"Requires-Python: {project['requires-python']}")
    lines += [f"Requires-Dist: {d}" for d in project.get("dependencies", [])]
    readme = HERE / str(project.get("readme", ""))
    body = readme.read_text() if readme.is_file() else ""
    if body:
        lines.append("Description-Content-Type: text/markdown")
    return "\n".join(lines) + "\n\n" + body


def _entry_points(project: dict) -> str:
    out = []
    for group, entries in project.get("entry-points", {}).items():
        out.append(f"[{group}]")
        out += [f"{k} = {v}" for k, v in entries.items()]
        out.append("")
    return "\n".join(out)


def _files(project: dict, packages: list[str]) -> dict[str, bytes]:
    files: dict[str, bytes] = {}
    for pkg in packages:
        for path in sorted((HERE / pkg).rglob("*.py")):
            files[path.relative_to(HERE).as_posix()] = path.read_bytes()
    info = f"{_dist(project['name'])}-{project['version']}.dist-info"
    files[f"{info}/METADATA"] = _metadata(project).encode()
    files[f"{info}/WHEEL"] = (b"Wheel-Version: 1.0\nGenerator: _build.py\nRoot-Is-Purelib: true\n"
                              b"Tag: py3-none-any\n")
    files[f"{info}/entry_points.txt"] = _entry_points(project).encode()
    return files


def _record(files: dict[str, bytes], info: str) -> bytes:
    rows = []
    for name, data in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
        rows.append(f"{name},sha256={digest},{len(data)}")
    rows.append(f"{info}/RECORD,,")
    return ("\n".join(rows) + "\n").encode()


def get_requires_for_build_wheel(config_settings=None) -> list[str]:
    return []


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None) -> str:
    project, packages = _project()
    files = _files(project, packages)
    info = f"{_dist(project['name'])}-{project['version']}.dist-info"
    name = f"{_dist(project['name'])}-{project['version']}-py3-none-any.whl"
    with zipfile.ZipFile(Path(wheel_directory) / name, "w", zipfile.ZIP_DEFLATED) as zf:
        for path, data in files.items():
            zf.writestr(path, data)
        zf.writestr(f"{info}/RECORD", _record(files, info))
    return name
