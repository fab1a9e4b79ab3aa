"""Write the five Jangseong survey plans (missions/jangseong_*.csv) as WGS84 waypoints.

The lake site is 35 deg 21' 30.2" N, 126 deg 49' 17.7" E. The five tracks cover one survey
area of about 265 m x 185 m, as a survey would build it up over several sorties:

1. north-south lines over the west block (993 m)
2. east-west tie lines across the area (880 m)
3. north-south lines over the east block (1230 m)
4. one loop around the west block, all turns to starboard (759 m: every leg heading of the
   compass, about 290 deg of the heading circle in the log, against 200 deg for the lawnmowers)
5. east-west lines over the whole area (2298 m)

Run ``python missions/make_jangseong.py`` from the project root to rewrite them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from asvsim.geo import LocalFrame
from asvsim.guidance.patterns import path_length_m

ORIGIN = LocalFrame(35.0 + 21 / 60 + 30.2 / 3600, 126.0 + 49 / 60 + 17.7 / 3600)


def lines(fixed: list[float], lo: float, hi: float, north_south: bool) -> np.ndarray:
    """Boustrophedon through lines at the ``fixed`` coordinates spanning lo..hi."""
    pts = []
    for j, f in enumerate(fixed):
        a, b = (lo, hi) if j % 2 == 0 else (hi, lo)
        pts += [(a, f), (b, f)] if north_south else [(f, a), (f, b)]
    return np.asarray(pts, float)


PLANS = {
    "jangseong_1": lines([0.0, 20.0, 40.0, 60.0, 80.0], 0.0, 182.6, north_south=True),
    "jangseong_2": lines([10.0, 50.0, 90.0, 130.0], -5.0, 185.0, north_south=False),
    "jangseong_3": lines([110.0, 140.0, 170.0, 200.0, 230.0, 260.0], 0.0, 180.0, north_south=True),
    "jangseong_4": np.array([[0.0, 0.0], [179.5, 0.0], [179.5, 200.0], [0.0, 200.0], [0.0, 0.0]]),
    "jangseong_5": lines([0.0, 25.0, 50.0, 75.0, 100.0, 125.0, 150.0, 175.0], -5.0, 260.4, north_south=False),
}


def main() -> None:
    here = Path(__file__).parent
    for name, wp in PLANS.items():
        lat, lon = ORIGIN.to_geodetic(wp[:, 0], wp[:, 1])
        rows = "\n".join(f"{a:.8f},{o:.8f}" for a, o in zip(lat, lon, strict=True))
        (here / f"{name}.csv").write_text("lat_deg,lon_deg\n" + rows + "\n")
        print(f"{name}: {len(wp)} waypoints, {path_length_m(wp):.0f} m")


if __name__ == "__main__":
    main()
