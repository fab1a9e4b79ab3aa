"""The CLI's start-up stays light: command modules import their machinery inside run()."""

import subprocess
import sys

HEAVY = (
    "scipy",
    "numba",
    "xarray",
    "matplotlib",
    "control",
    "filterpy",
    "gymnasium",
    "pandas",
    "distributed",
)


def test_cli_parser_imports_no_heavy_module():
    code = (
        "import sys; from asvsim.cli import build_parser; build_parser(); "
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "", f"imported at start-up: {r.stdout.strip()}"
