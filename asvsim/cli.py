"""The ``asvsim`` command: one sub-command per module of :mod:`asvsim.commands`.

User mistakes (:class:`~asvsim.errors.AsvsimError`) print one line on stderr and exit 2;
no traceback is shown for them.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import re
import sys
from collections.abc import Sequence

from asvsim import __version__, commands
from asvsim.errors import AsvsimError

#: What argparse should take for a negative number (a value, not an option): argparse's own
#: pattern misses exponents (``--alt-m -5e3``), ``-inf``/``-nan`` (refused later, by name) and
#: comma lists that start with a negative number (``--reference-ned -4000,300,39000``).
_NUM = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|inf|infinity|nan"
NEGATIVE_NUMBER = re.compile(rf"^-({_NUM})(\s*,\s*[-+]?({_NUM}))*$", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    """argparse's parser with usage errors on one line, as every other error of the CLI."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every discovered sub-command registered."""
    parser = _Parser(
        prog="asvsim",
        description="Testbed for autonomous surface vehicles that map the geomagnetic field.",
    )
    parser.add_argument("--version", action="version", version=f"asvsim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        p = module.add_parser(sub)
        p._negative_number_matcher = NEGATIVE_NUMBER  # argparse's private hook, same in 3.11-3.13
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error (printed on one line)
        return exc.code if isinstance(exc.code, int) else 2
    args._argv = argv  # the command line, recorded in each output folder's manifest.json
    try:
        return int(args._run(args) or 0)
    except AsvsimError as exc:
        print(f"asvsim {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"asvsim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
