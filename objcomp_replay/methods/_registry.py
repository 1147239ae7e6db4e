"""Method names to method objects: the built-ins of this package and other distributions' plugins.

Built-ins are the public modules of ``objcomp_replay.methods`` (each defines ``METHOD``), so a new
built-in method is one new module. Other distributions add methods through the entry-point group
``objcomp_replay.methods`` (entry point name = method name, object = a method); they are found
with ``importlib.metadata`` once per process (a scan of the installed distributions costs ~0.1 s,
too much for every decision), so installing a plugin needs no set-up step beyond the install.

Every command and analysis resolves method names here: an unknown name is an ``InputError`` (one
line, exit 2 from the CLI) naming the known ones, never a silent fall-back.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
from importlib import metadata

from objcomp_replay.errors import InputError
from objcomp_replay.methods._base import Method

ENTRY_POINT_GROUP = "objcomp_replay.methods"


def _check(obj: object, name: str, where: str) -> Method:
    if not isinstance(obj, Method):
        raise InputError(f"method {name!r} from {where} is not a method (it needs name, "
                         "hallucinates, colour, order, decide and choose)")
    if obj.name != name:
        raise InputError(f"method {name!r} from {where} calls itself {obj.name!r}")
    return obj


def builtin_methods() -> dict[str, Method]:
    """The methods shipped in this package (the paper's four), by name."""
    import objcomp_replay.methods as package

    out: dict[str, Method] = {}
    for info in pkgutil.iter_modules(package.__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{package.__name__}.{info.name}")
        obj = getattr(module, "METHOD", None)
        name = getattr(obj, "name", info.name)
        out[str(name)] = _check(obj, str(name), f"module {module.__name__}")
    return out


def plugin_methods() -> dict[str, Method]:
    """The methods other installed distributions register in ``objcomp_replay.methods``."""
    out: dict[str, Method] = {}
    builtin = builtin_methods()
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        where = f"entry point {ep.value}"
        if ep.name in builtin:
            raise InputError(f"method {ep.name!r} from {where} clashes with the built-in method")
        try:
            obj = ep.load()
        except Exception as exc:  # a broken plugin is the user's to fix: say which and why
            raise InputError(f"method {ep.name!r} from {where} cannot be loaded: "
                             f"{type(exc).__name__}: {exc}") from None
        out[ep.name] = _check(obj, ep.name, where)
    return out


@functools.cache
def _discovered() -> tuple[Method, ...]:
    found = {**builtin_methods(), **plugin_methods()}
    return tuple(sorted(found.values(), key=lambda m: (float(m.order), m.name)))


def all_methods() -> dict[str, Method]:
    """Every known method by name, in order (``order``, then name)."""
    return {m.name: m for m in _discovered()}


def names() -> list[str]:
    """Every known method's name, in order: the paper's (simplest first), then plugins by their
    ``order`` (ties by name)."""
    return list(all_methods())


def builtin_names() -> list[str]:
    """The paper's methods (the built-ins), in the paper's order."""
    return [m.name for m in sorted(builtin_methods().values(), key=lambda m: (m.order, m.name))]


def get(name: str) -> Method:
    """The method called ``name``; InputError naming the known methods otherwise."""
    found = all_methods()
    if name not in found:
        raise InputError(f"unknown method {name!r}; choose one of {', '.join(found)}")
    return found[name]


def parse_methods(text: str) -> list[str]:
    """``m1,m2`` (or ``all``) to a list of known methods, in the order given (``all``: every
    known method, in order)."""
    found = all_methods()
    wanted = [m.strip() for m in text.split(",") if m.strip()]
    if wanted == ["all"]:
        return list(found)
    unknown = [m for m in wanted if m not in found]
    if unknown or not wanted:
        raise InputError(f"unknown method(s) {', '.join(map(repr, unknown)) or '(none)'}; choose from "
                         f"{', '.join(found)} or 'all'")
    return list(dict.fromkeys(wanted))
