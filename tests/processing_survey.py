"""Synthetic survey tracks with round turns and tie lines, for the processing tests.

Independent of asvsim: straight lines joined by semicircular turns, sampled at a constant
speed, with optional GNSS-like position noise. Each generator returns the positions, the
time, the heading (course of the true path, degrees clockwise from north) and the true line
id (-1 on turns) and tie flag of each sample.
"""

from __future__ import annotations

import numpy as np


def _leg(p0, p1, step):
    d = np.asarray(p1, float) - np.asarray(p0, float)
    L = float(np.hypot(*d))
    s = np.arange(0.0, L, step)
    return np.asarray(p0, float) + s[:, None] * d / L


def _arc(p0, p1, step, side):
    """Half circle from p0 to p1 bulging to ``side`` (+1 left of the p0->p1 chord... any)."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    c = 0.5 * (p0 + p1)
    r = 0.5 * float(np.hypot(*(p1 - p0)))
    a0 = np.arctan2(*(p0 - c)[::-1])
    n = max(int(np.pi * r / step), 2)
    a = a0 + side * np.linspace(0.0, np.pi, n, endpoint=False)
    return c + r * np.column_stack([np.cos(a), np.sin(a)])


def survey(
    n_lines=6,
    spacing_m=20.0,
    length_m=160.0,
    ties=(),
    step_m=0.3,
    speed_mps=1.0,
    noise_m=0.0,
    rng=None,
    turn_m=None,
):
    """North-south lawnmower (easting = k * spacing) plus east-west ties at northings ``ties``.

    Returns xy (n, 2) easting/northing, time_s, heading_deg, line (true id, -1 on turns),
    tie (0/1).
    """
    pts, line, tie = [], [], []
    k_line = 0
    legs = []
    for k in range(n_lines):
        x = k * spacing_m
        a, b = (x, 0.0), (x, length_m)
        legs.append((a, b) if k % 2 == 0 else (b, a))
    width = (n_lines - 1) * spacing_m
    for j, y in enumerate(ties):
        a, b = (-10.0, y), (width + 10.0, y)
        legs.append((b, a) if j % 2 == 0 else (a, b))  # the first tie starts at the east end
    for i, (a, b) in enumerate(legs):
        if i:
            prev = legs[i - 1][1]
            if abs(prev[0] - a[0]) > 1e-9 and abs(prev[1] - a[1]) > 1e-9 or i == n_lines:
                seg = _leg(prev, a, step_m)  # a straight transit to the ties
            else:
                seg = _arc(prev, a, step_m, 1 if i % 2 else -1)
            pts.append(seg)
            line.append(np.full(len(seg), -1))
            tie.append(np.zeros(len(seg), int))
        seg = _leg(a, b, step_m)
        pts.append(seg)
        line.append(np.full(len(seg), k_line))
        tie.append(np.full(len(seg), int(i >= n_lines)))
        k_line += 1
    xy = np.vstack(pts)
    d = np.gradient(xy, axis=0)
    heading = np.rad2deg(np.arctan2(d[:, 0], d[:, 1]))
    t = np.arange(len(xy)) * step_m / speed_mps
    if noise_m:
        xy = xy + (rng or np.random.default_rng(0)).normal(0.0, noise_m, xy.shape)
    return xy, t, heading, np.concatenate(line), np.concatenate(tie)
