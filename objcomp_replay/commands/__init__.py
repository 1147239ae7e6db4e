"""Sub-commands of ``objcomp-replay``: each module here defines ``register(subparsers)``.

The CLI discovers the modules of this package, so a new command is one new file and never an edit
of a shared list. ``register`` adds a sub-parser and sets ``func`` to a callable taking the parsed
arguments and returning the exit code.
"""
