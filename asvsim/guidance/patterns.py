"""Survey patterns that produce waypoint lists in local (north, east) metres.

- :func:`lawnmower`: parallel lines across a polygon at a given spacing and heading, flown
  alternately (boustrophedon); ``turn_side`` chooses the side of the first turn. Because the
  turns alternate, the headings seen are the line heading, its reciprocal and the half circle
  the turns sweep: half of the heading circle (docs/guidance.md; calibration reports it).
  With ``tie_spacing_m`` it then flies tie lines across the survey lines (perpendicular, at
  that spacing), the lines that crossover levelling ties the survey lines together with.
- :func:`racetrack`: two straights joined by half circles, flown in one sense for a number of
  laps, so every heading is seen.
- :func:`cloverleaf`: ``legs`` straight legs through one point at equally spaced headings (4:
  north, east, south, west), the heading test of a magnetometer installation: the field at the
  centre is the same on every leg, so what differs between the legs is heading error.
"""

from __future__ import annotations

import numpy as np

from asvsim.errors import ScenarioError


def _polygon_chords(poly: np.ndarray, offset: float) -> list[float]:
    """Along-line coordinates where the line v = offset crosses the polygon edges (u, v frame)."""
    xs = []
    n = len(poly)
    for i in range(n):
        (u0, v0), (u1, v1) = poly[i], poly[(i + 1) % n]
        if (v0 <= offset < v1) or (v1 <= offset < v0):
            xs.append(u0 + (offset - v0) * (u1 - u0) / (v1 - v0))
    return sorted(xs)


def lawnmower(
    polygon_m: list,
    spacing_m: float,
    direction_rad: float,
    turn_side: str = "right",
    tie_spacing_m: float = 0.0,
) -> np.ndarray:
    """Waypoints of a lawnmower survey over a simple polygon.

    Parameters
    ----------
    polygon_m : list of [north, east]
        Vertices of the survey area (at least 3), in order.
    spacing_m : float
        Distance between adjacent lines.
    direction_rad : float
        Heading of the first line, clockwise from north.
    turn_side : {"right", "left"}
        Side of the first turn: the second line lies to starboard ("right") or port of the first.
    tie_spacing_m : float
        When > 0, after the survey lines, tie lines perpendicular to them at this spacing
        (a lawnmower of the same polygon turned by 90 degrees, started at the end nearer to the
        last survey line's end).

    Returns
    -------
    ndarray, shape (K, 2)
        (north, east) of the line end points in flight order (survey lines, then ties).
    """
    poly = np.asarray(polygon_m, float)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
        raise ScenarioError("[mission] polygon_m: a lawnmower needs at least 3 [north, east] vertices")
    if spacing_m <= 0:
        raise ScenarioError("[mission] line_spacing_m must be positive")
    along = np.array([np.cos(direction_rad), np.sin(direction_rad)])
    right = np.array([-along[1], along[0]])  # starboard of the line heading
    side = 1.0 if turn_side == "right" else -1.0
    uv = np.column_stack([poly @ along, side * (poly @ right)])
    v_min, v_max = uv[:, 1].min(), uv[:, 1].max()
    offsets = np.arange(v_min + 0.5 * spacing_m, v_max, spacing_m)
    if len(offsets) == 0:
        offsets = np.array([0.5 * (v_min + v_max)])
    pts = []
    for j, v in enumerate(offsets):
        xs = _polygon_chords(uv, v)
        if len(xs) < 2:
            continue
        a, b = xs[0], xs[-1]
        seg = [(a, v), (b, v)] if j % 2 == 0 else [(b, v), (a, v)]
        pts.extend(seg)
    if len(pts) < 2:
        raise ScenarioError("[mission] polygon_m: no survey line fits inside the polygon")
    uv_pts = np.asarray(pts)
    wp = uv_pts[:, :1] * along + side * uv_pts[:, 1:] * right
    if tie_spacing_m and tie_spacing_m > 0:
        ties = tie_lines(polygon_m, tie_spacing_m, direction_rad, wp[-1])
        wp = np.vstack([wp, ties])
    return wp


def tie_lines(
    polygon_m: list, tie_spacing_m: float, direction_rad: float, start_ne: np.ndarray
) -> np.ndarray:
    """Waypoints of the tie lines of a lawnmower with lines along ``direction_rad``: a lawnmower
    of the polygon along ``direction_rad + pi/2``, flown from the end nearer ``start_ne``."""
    best = None
    for turn in ("right", "left"):
        for d in (direction_rad + 0.5 * np.pi, direction_rad - 0.5 * np.pi):
            w = lawnmower(polygon_m, tie_spacing_m, d, turn)
            dist = float(np.hypot(*(w[0] - np.asarray(start_ne, float))))
            if best is None or dist < best[0]:
                best = (dist, w)
    return best[1]


def cloverleaf(
    center_m: tuple[float, float], length_m: float, direction_rad: float, legs: int = 4
) -> np.ndarray:
    """Waypoints of a cloverleaf heading test: ``legs`` straight legs of ``length_m`` through
    ``center_m``, at headings ``direction_rad + k 2 pi / legs`` (k = 0 .. legs-1), each from
    its start ``c - L/2 u_k`` to its end ``c + L/2 u_k`` (``u_k`` the unit vector of heading k).

    Returns
    -------
    ndarray, shape (2 legs, 2)
        (north, east) of the legs' start and end points in flight order.
    """
    if legs < 2:
        raise ScenarioError("[mission] legs: a cloverleaf needs at least 2 legs")
    if length_m <= 0:
        raise ScenarioError("[mission] length_m must be positive")
    c = np.asarray(center_m, float)
    pts = []
    for k in range(legs):
        a = direction_rad + 2.0 * np.pi * k / legs
        u = np.array([np.cos(a), np.sin(a)])
        pts.extend([c - 0.5 * length_m * u, c + 0.5 * length_m * u])
    return np.asarray(pts)


def racetrack(
    center_m: tuple[float, float],
    length_m: float,
    width_m: float,
    direction_rad: float,
    laps: int = 1,
    turn_points: int = 6,
) -> np.ndarray:
    """Waypoints of a racetrack flown clockwise (right turns) ``laps`` times.

    Returns
    -------
    ndarray, shape (K, 2)
        (north, east) waypoints, starting at the beginning of the first straight.
    """
    along = np.array([np.cos(direction_rad), np.sin(direction_rad)])
    right = np.array([-along[1], along[0]])
    c = np.asarray(center_m, float)
    h, r = 0.5 * length_m, 0.5 * width_m
    pts = []
    for _ in range(laps):
        pts.append(c - h * along)
        pts.append(c + h * along)
        for a in np.linspace(0, np.pi, turn_points + 2)[1:-1]:  # right turn around the far end
            pts.append(c + h * along + r * np.sin(a) * along + r * (1 - np.cos(a)) * right)
        pts.append(c + h * along + 2 * r * right)
        pts.append(c - h * along + 2 * r * right)
        for a in np.linspace(0, np.pi, turn_points + 2)[1:-1]:
            pts.append(c - h * along - r * np.sin(a) * along + r * (1 + np.cos(a)) * right)
    pts.append(c - h * along)
    return np.asarray(pts)


def path_length_m(waypoints: np.ndarray) -> float:
    """Length of the polyline through the waypoints."""
    w = np.asarray(waypoints, float)
    return float(np.sum(np.hypot(*np.diff(w, axis=0).T)))
