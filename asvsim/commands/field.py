"""``asvsim field``: the core-field model's elements at a position and date."""

from __future__ import annotations

import argparse
import math

# The model names as a literal (FIELD_MODELS, tested against asvsim.field.MODEL_CHOICES):
# importing asvsim.field here would load numba at every CLI start (asvsim/commands/__init__.py).
from asvsim.commands.calibrate import FIELD_MODELS
from asvsim.errors import FieldModelError


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``asvsim field``."""
    p = subparsers.add_parser(
        "field",
        help="print the reference (core) field X, Y, Z, H, F and D, I at a position and date",
        description=(
            "Evaluate a core-field model (WMM or IGRF) at a WGS84 position and print X, Y, Z, "
            "H, F in nT and D, I in degrees, one per line ('X_nT = ...'), after a line naming "
            "the model used ('model = WMM2015'). X north, Y east, Z down; D east of true north; "
            "I positive down. --model auto (default) picks the WMM release valid at the date "
            "(the original release of each epoch) and IGRF14 outside every WMM."
        ),
    )
    # Values are parsed in run() so that bad input gives the one-line AsvsimError.
    p.add_argument("--lat", required=True, metavar="DEG", help="geodetic latitude, degrees north")
    p.add_argument("--lon", required=True, metavar="DEG", help="longitude, degrees east")
    p.add_argument("--alt-m", default="0", metavar="M", help="height above the WGS84 ellipsoid (m)")
    p.add_argument("--date", required=True, metavar="YYYY-MM-DD", help="date (or a decimal year)")
    p.add_argument(
        "--model",
        default="auto",
        metavar="NAME",
        help=f"one of {', '.join(FIELD_MODELS)} (default auto)",
    )
    p.add_argument("--allow-extrapolation", action="store_true", help="evaluate outside the model's validity")
    return p


def _number(text: str, option: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    from asvsim.commands import number

    return number(text, option, lo, hi, FieldModelError)


def run(args: argparse.Namespace) -> int:
    """Print the field elements; raise FieldModelError on bad input."""
    from asvsim.errors import ModelValidityError
    from asvsim.field.reference import reference_field, resolve_model
    from asvsim.frames import field_elements

    lat = _number(args.lat, "--lat", -90.0, 90.0)
    lon = _number(args.lon, "--lon", -180.0, 360.0)
    alt = _number(args.alt_m, "--alt-m")
    try:
        b = reference_field(
            lat, lon, alt, args.date, args.model, allow_extrapolation=args.allow_extrapolation
        )
    except ModelValidityError as exc:
        raise FieldModelError(
            f"{exc.problem}; pick a --model that covers it (--model auto covers 1900-2030) "
            "or pass --allow-extrapolation"
        ) from None
    used = resolve_model(args.model, args.date)
    el = field_elements(b)
    print(f"model = {used}")
    for name in ("X", "Y", "Z", "H", "F"):
        print(f"{name}_nT = {float(el[name]):.1f}")
    for name in ("D", "I"):
        print(f"{name}_deg = {math.degrees(float(el[name])):.3f}")
    return 0
