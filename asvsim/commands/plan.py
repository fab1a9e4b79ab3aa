"""``asvsim plan ACTION``: mission plans for a ground station.

``asvsim plan export SCENARIO.toml --format plan|wpl --out FILE`` writes the scenario's
waypoints (its pattern or plan file, resolved to WGS84 through its local frame) with the speed
set-point (DO_CHANGE_SPEED), the acceptance radius and the home (start) position, as a
QGroundControl ``.plan`` or a ``QGC WPL 110`` file, to upload to a real boat. A thin face on
:func:`asvsim.mission.plans.scenario_mission` and :mod:`asvsim.guidance.qgc` (see
docs/data.md). The scenario and FILE are checked before anything is written; FILE is written
atomically and an existing FILE is replaced only with ``--force``.

The sub-action layout leaves room for ``plan show`` / ``plan import`` later.
"""

from __future__ import annotations

import argparse
from pathlib import Path

#: Formats written (the keys of ``asvsim.guidance.qgc.WRITERS``; literal so the CLI starts
#: without numpy) and the file suffixes that choose one when --format is left out.
FORMATS = ("plan", "wpl")
SUFFIX_FORMATS = {".plan": "plan", ".waypoints": "wpl", ".wpl": "wpl", ".txt": "wpl"}


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``asvsim plan`` and its actions."""
    p = subparsers.add_parser(
        "plan",
        help="mission plans: export a scenario's waypoints for QGroundControl / Mission Planner",
        description="Mission plans for a ground station (QGroundControl .plan, QGC WPL 110).",
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    e = actions.add_parser(
        "export",
        help="write a scenario's waypoints and speed as a .plan or QGC WPL 110 file",
        description=(
            "Write the scenario's waypoints (WGS84, through its [location] frame) with the speed "
            "set-point (DO_CHANGE_SPEED), acceptance radius and home position."
        ),
    )
    e.add_argument("scenario", metavar="SCENARIO.toml", help="scenario file")
    e.add_argument(
        "--format",
        choices=FORMATS,
        default=None,
        help="plan (QGroundControl JSON) or wpl (QGC WPL 110 text); default: from the --out suffix "
        "(.plan; .waypoints, .wpl, .txt)",
    )
    e.add_argument("--out", required=True, metavar="FILE", help="the mission file to write")
    e.add_argument("--force", action="store_true", help="replace an existing FILE")
    return p


def run(args: argparse.Namespace) -> int:
    """Dispatch the action."""
    return _export(args)


def _export(args: argparse.Namespace) -> int:
    from asvsim.commands import check_scenario_file
    from asvsim.errors import MissionFileError
    from asvsim.guidance.qgc import WRITERS
    from asvsim.io import check_output_file
    from asvsim.mission.plans import scenario_mission
    from asvsim.mission.scenario import Scenario
    from asvsim.vessel.params import KNOT_MPS

    check_scenario_file(args.scenario)
    scenario = Scenario.load(args.scenario)
    inputs = [args.scenario]
    if scenario.cfg["mission"]["pattern"] == "file":
        plan = Path(scenario.cfg["mission"]["plan"])
        inputs.append(str(plan if plan.is_absolute() else scenario.base_dir / plan))
    out = check_output_file(args.out, args.force, tuple(inputs))
    fmt = args.format or SUFFIX_FORMATS.get(out.suffix.lower())
    if fmt is None:
        raise MissionFileError(
            f"--out {args.out}: give --format plan or wpl (or a .plan / .waypoints file name)"
        )
    mission = scenario_mission(scenario)
    WRITERS[fmt](out, mission)
    print(
        f"wrote {args.out} ({fmt}): {len(mission.lat_deg)} waypoints, speed {mission.speed_mps:.3f} m/s "
        f"({mission.speed_mps / KNOT_MPS:.3f} kn), home {mission.home_deg[0]:.7f}, {mission.home_deg[1]:.7f}"
    )
    return 0
