"""Decision methods: one module per built-in method, entry points for other distributions'.

``get(name)`` resolves a method name (every command and analysis that takes one goes through it),
``names()`` lists them without importing plugins, ``ordered`` sorts names by the order the methods
declare, ``listing()`` reports every one with its origin; ``decide`` runs one decision step of any
of them. A method implements the small protocol ``Method`` (``_base.py``); a distribution adds one
through the entry-point group ``objcomp_replay.methods`` (entry point name = method name, object =
a method), a new built-in is one new public module here defining ``METHOD``. See
docs/architecture.md.
"""

from objcomp_replay.methods._base import Choice, DecisionInputs, Method, SolverReplay
from objcomp_replay.methods._decide import SharedTables, decide
from objcomp_replay.methods._registry import (ENTRY_POINT_GROUP, builtin_names, get, listing,
                                              names, ordered, parse_methods)

__all__ = ["Choice", "DecisionInputs", "ENTRY_POINT_GROUP", "Method", "SharedTables", "SolverReplay",
           "builtin_names", "decide", "get", "listing", "names", "ordered", "parse_methods"]
