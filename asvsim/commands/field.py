"""``asvsim field``: the core-field model's elements at a position and date."""

from __future__ import annotations

import argparse
import math

from asvsim.commands.calibrate import FIELD_MODELS as MODELS  # literal: no numba at start-up
from asvsim.errors import FieldModelError


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``asvsim field``."""
    p = subparsers.add_parser(
        "field",
        help="print the reference (core) field X, Y, Z, H, F and D, I at a position and date",
        description=(
            "Evaluate a core-field model (WMM or IGRF) at a WGS84 position and print X, Y, Z, "
            "H, F in nT and D, I in degrees, one per line ('X_nT = ...'). X north, Y east, "
            "Z down; D east of true north; I positive down."
        ),
    )
    # Values are parsed in run() so that bad input gives the one-line AsvsimError.
    p.add_argument("--lat", required=True, metavar="DEG", help="geodetic latitude, degrees north")
    p.add_argument("--lon", required=True, metavar="DEG", help="longitude, degrees east")
    p.add_argument("--alt-m", default="0", metavar="M", help="height above the WGS84 ellipsoid (m)")
    p.add_argument("--date", required=True, metavar="YYYY-MM-DD", help="date (or a decimal year)")
    p.add_argument(
        "--model",
        default="WMM2025",
        metavar="NAME",
        help=f"one of {', '.join(MODELS)} (default WMM2025)",
    )
    p.add_argument("--allow-extrapolation", action="store_true", help="evaluate outside the model's validity")
    return p


def _number(text: str, option: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    from asvsim.commands import number

    return number(text, option, lo, hi, FieldModelError)


def run(args: argparse.Namespace) -> int:
    """Print the field elements; raise FieldModelError on bad input."""
    from asvsim.field.reference import reference_field
    from asvsim.frames import field_elements

    b = reference_field(
        _number(args.lat, "--lat", -90.0, 90.0),
        _number(args.lon, "--lon", -180.0, 360.0),
        _number(args.alt_m, "--alt-m"),
        args.date,
        args.model,
        allow_extrapolation=args.allow_extrapolation,
    )
    el = field_elements(b)
    for name in ("X", "Y", "Z", "H", "F"):
        print(f"{name}_nT = {float(el[name]):.1f}")
    for name in ("D", "I"):
        print(f"{name}_deg = {math.degrees(float(el[name])):.3f}")
    return 0
