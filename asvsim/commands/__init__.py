"""Sub-commands of the ``asvsim`` CLI.

Each module in this package defines one sub-command with two functions::

    def add_parser(subparsers) -> argparse.ArgumentParser   # declare name, help and options
    def run(args) -> int                                     # do it; return the exit status

The CLI discovers every module here, so adding a command is adding a file. Because every
invocation imports every command module, a module here imports only the standard library at
its top; whatever ``run`` needs (numpy, the simulator, xarray...) is imported inside ``run``.
A test holds this line, so a mistyped scenario is reported in a fraction of a second.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

#: The rule for an existing output folder, shown in every writing command's help.
OUT_HELP = (
    "output folder; written whole: into a temporary folder beside it, renamed into place when "
    "complete (with a manifest.json of the files and their sha256). An existing folder is replaced "
    "as a whole when asvsim wrote it (it holds manifest.json); any other non-empty folder needs --force"
)
FORCE_HELP = "replace an existing non-empty --out folder that asvsim did not write (no manifest.json)"


def add_output_options(p: argparse.ArgumentParser, default: str | None = None) -> None:
    """Add ``--out DIR`` (required unless ``default``) and ``--force``."""
    if default is None:
        p.add_argument("--out", required=True, metavar="DIR", help=OUT_HELP)
    else:
        p.add_argument("--out", default=default, metavar="DIR", help=f"{OUT_HELP} (default: {default})")
    p.add_argument("--force", action="store_true", help=FORCE_HELP)


def check_output(args: argparse.Namespace, inputs: tuple = (), markers: tuple[str, ...] = ()) -> None:
    """Refuse ``args.out`` now, before any work (see :func:`asvsim.io.check_output_folder`)."""
    from asvsim.io import check_output_folder

    check_output_folder(args.out, args.force, inputs, markers)


def output_folder(
    args: argparse.Namespace, inputs: tuple = (), markers: tuple[str, ...] = (), seed_files: tuple = ()
) -> Any:
    """The context manager that yields the temporary folder to write ``args.out`` into
    (:func:`asvsim.io.output_folder`), with the command line and version for the manifest."""
    from asvsim import __version__
    from asvsim.io import output_folder as _output_folder

    command = ["asvsim", *getattr(args, "_argv", [])]
    return _output_folder(args.out, args.force, command, __version__, inputs, markers, seed_files)


def number(
    text: str, option: str, lo: float = -math.inf, hi: float = math.inf, error: type | None = None
) -> float:
    """``text`` as a finite float in [lo, hi], or the command's error naming the option."""
    from asvsim.errors import AsvsimError

    err = error or AsvsimError
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise err(f"{option} {text!r} is not a number") from None
    if math.isnan(value):
        raise err(f"{option} {text!r} is not a number (NaN)")
    if math.isinf(value):
        raise err(f"{option} {text!r} is infinite")
    if not lo <= value <= hi:
        raise err(f"{option} {value:g} is outside [{lo:g}, {hi:g}]")
    return value


def check_scenario_file(path: str) -> None:
    """A scenario path that is a folder, missing, binary or not UTF-8: the one-line error now."""
    from asvsim.data.table import read_text
    from asvsim.errors import ScenarioError

    read_text(path, "scenario TOML file", ScenarioError)
