"""The ``objcomp-replay`` command: discovers sub-commands and turns errors into one clear line."""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from objcomp_replay import __version__, commands
from objcomp_replay.errors import ObjcompError


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as one line (exit 2) instead of a usage dump."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="objcomp-replay",
        description="Simulate, record, replay and compare manipulation under object composition "
        "uncertainty (Pajarinen, Lundell, Kyrki).",
    )
    parser.add_argument("--version", action="version", version=f"objcomp-replay {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("objcomp-replay: interrupted", file=sys.stderr)
        return 130
    except (ObjcompError, FileNotFoundError, IsADirectoryError, PermissionError, ValueError) as exc:
        print(f"objcomp-replay {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
