"""The ``mesofoam`` command line.

Each module in ``mesofoam.commands`` defines ``register(subparsers)``, adding its subcommand(s) with a
``func(args) -> int`` default. Errors meant for users are :class:`mesofoam.core.errors.MesofoamError`: they are
printed as one line ``mesofoam: error: ...`` and the exit status is 2, with no traceback.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from . import __version__
from .core.errors import MesofoamError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own usage errors: one line, exit 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The command-line parser. Each module of ``mesofoam.commands`` registers the command of its own
    name; when ``argv`` starts with one, only that module is imported (a command's start-up pays for
    itself alone), else all of them (``--help``, and an unknown command's error lists every command)."""
    parser = _Parser(prog="mesofoam", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"mesofoam {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    from . import commands

    names = sorted(m.name for m in pkgutil.iter_modules(commands.__path__) if not m.name.startswith("_"))
    if argv and argv[0] in names:
        names = [argv[0]]
    for name in names:
        importlib.import_module(f"{commands.__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except MesofoamError as exc:
        sys.stderr.write(f"mesofoam: error: {exc}\n")
        return exc.exit_status
    except KeyboardInterrupt:
        sys.stderr.write("mesofoam: interrupted; results written so far are kept\n")
        return 130


if __name__ == "__main__":
    sys.exit(main())
