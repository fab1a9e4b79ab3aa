"""Heading guidance laws and the waypoint switching rule (docs/guidance.md).

Notation: previous waypoint p = (x_p, y_p), target t = (x_t, y_t), vessel c = (x_c, y_c), all in
local north/east metres; heading psi_c clockwise from north.

- LOS (pure pursuit): psi_d = atan2(y_t - y_c, x_t - x_c).
- Cross-track error: alpha = atan2(y_t - y_p, x_t - x_p), beta = alpha - psi_d,
  d_e = sin(beta) |t - c|: positive when the vessel is to starboard of the line p -> t.
- Blended (default): psi_ct = alpha - atan(k_ct d_e) is the cross-track-corrected path
  heading and the command is psi_ct + w wrap(psi_LOS - psi_ct) with the LOS weight
  w = max(1 - exp(-(e_alpha / sigma_psi)^2), exp(-s / sigma_s)); e_alpha = wrap(alpha - psi_c)
  is how far the bow still points off the path and s the distance run since the last switch.
  Right after a switch (s small) or while the bow is far off the new leg, LOS dominates; once
  the heading has converged the cross-track term pulls the vessel onto the line.
- Lookahead LOS: psi_d = alpha - atan(d_e / Delta).
- ILOS (integral LOS, for steady currents): psi_d = alpha - atan((d_e + kappa y_int) / Delta),
  y_int_dot = Delta d_e / (Delta^2 + (d_e + kappa y_int)^2).
- Switching: to the next waypoint when |t - c| < R_acc or when the vessel has passed the
  perpendicular to the leg at t ((t - p) . (c - t) > 0), whichever comes first. One switch per
  control tick at most, so no waypoint is ever skipped.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from asvsim.config import Key
from asvsim.frames import wrap  # re-exported: control and envs import it from here
from asvsim.jit import kernel

GUIDANCE_LAWS: dict[str, int] = {"blended": 0, "los": 1, "lookahead": 2, "ilos": 3}


#: The [guidance] keys of a scenario (type, default, unit, range, meaning).
GUIDANCE_KEYS = {
    "law": Key(str, "blended", "heading guidance law", choices=tuple(GUIDANCE_LAWS)),
    "acceptance_radius_m": Key(float, 3.0, "waypoint acceptance radius", "m", 0.1, 1000),
    "lookahead_m": Key(float, 8.0, "lookahead distance Delta (lookahead, ilos)", "m", 0.1, 1000),
    "ilos_gain": Key(float, 0.2, "ILOS integral gain kappa", "-", 0, 10),
    "cross_track_gain_per_m": Key(float, 0.15, "k_ct of the blended law's path term", "1/m", 0, 10),
    "blend_heading_scale_deg": Key(float, 20.0, "sigma_psi of the blending weight", "deg", 0.1, 180),
    "blend_distance_scale_m": Key(float, 5.0, "sigma_s of the blending weight", "m", 0.01, 10000),
}

# guidance parameter row
(G_LAW, G_LOOKAHEAD, G_ILOS_GAIN, G_CT_GAIN, G_BLEND_PSI, G_BLEND_S, G_ACCEPT, G_SPEED) = range(8)
NG = 8
# guidance state row
(S_K, S_PN, S_PE, S_YINT, S_DIST, S_DONE, S_LN, S_LE, S_PSI_E, S_CT, S_PSI_D) = range(11)
NS = 11


def guidance_params(cfg: Mapping, speed_mps: float) -> np.ndarray:
    """The (NG,) guidance parameter row from a scenario's ``[guidance]`` table (angles in
    degrees there) and the speed set-point in m/s."""
    gp = np.zeros(NG)
    gp[G_LAW] = GUIDANCE_LAWS[cfg["law"]]
    gp[G_LOOKAHEAD] = cfg["lookahead_m"]
    gp[G_ILOS_GAIN] = cfg["ilos_gain"]
    gp[G_CT_GAIN] = cfg["cross_track_gain_per_m"]
    gp[G_BLEND_PSI] = math.radians(cfg["blend_heading_scale_deg"])
    gp[G_BLEND_S] = cfg["blend_distance_scale_m"]
    gp[G_ACCEPT] = cfg["acceptance_radius_m"]
    gp[G_SPEED] = speed_mps
    return gp


@kernel
def path_errors(pn, pe, tn, te, cn, ce):
    """(psi_LOS, alpha, d_e) for previous waypoint p, target t and vessel c (see module doc)."""
    psi_los = math.atan2(te - ce, tn - cn)
    alpha = math.atan2(te - pe, tn - pn)
    dist = math.hypot(tn - cn, te - ce)
    d_e = math.sin(alpha - psi_los) * dist
    return psi_los, alpha, d_e


@kernel
def passed_target(pn, pe, tn, te, cn, ce, accept_m) -> bool:
    """True when the vessel is within ``accept_m`` of t or past the perpendicular at t."""
    if math.hypot(tn - cn, te - ce) < accept_m:
        return True
    return (tn - pn) * (cn - tn) + (te - pe) * (ce - te) > 0.0


@kernel
def heading_command(law, psi_los, alpha, d_e, psi_c, s_since_switch, y_int, gp):
    """Desired heading (rad) of guidance law ``law`` and the ILOS integrator's derivative."""
    if law == 1:  # los
        return psi_los, 0.0
    delta = gp[G_LOOKAHEAD]
    if law == 2:  # lookahead
        return wrap(alpha - math.atan(d_e / delta)), 0.0
    if law == 3:  # ilos
        e = d_e + gp[G_ILOS_GAIN] * y_int
        return wrap(alpha - math.atan(e / delta)), delta * d_e / (delta * delta + e * e)
    psi_ct = alpha - math.atan(gp[G_CT_GAIN] * d_e)
    e_alpha = wrap(alpha - psi_c)
    w = max(1.0 - math.exp(-((e_alpha / gp[G_BLEND_PSI]) ** 2)), math.exp(-s_since_switch / gp[G_BLEND_S]))
    return wrap(psi_ct + w * wrap(psi_los - psi_ct)), 0.0


@kernel
def guidance_tick(gs, gp, wp, n_wp, cn, ce, psi_c, dt):
    """Advance the waypoint manager by one control tick and return the desired heading.

    Parameters
    ----------
    gs : (NS,) guidance state, updated in place (target index, previous point, ILOS integral,
        distance since switch, done flag, last position, latest errors).
    gp : (NG,) guidance parameters. wp : (W, 2) waypoints (north, east); n_wp: how many.
    cn, ce, psi_c : navigation estimate of position (m) and heading (rad).
    dt : control period (s).

    Returns
    -------
    float
        Desired heading psi_d (rad); meaningless once ``gs[S_DONE]`` is set.
    """
    gs[S_DIST] += math.hypot(cn - gs[S_LN], ce - gs[S_LE])
    gs[S_LN], gs[S_LE] = cn, ce
    k = int(gs[S_K])
    if k >= n_wp:
        gs[S_DONE] = 1.0
        return psi_c
    if passed_target(gs[S_PN], gs[S_PE], wp[k, 0], wp[k, 1], cn, ce, gp[G_ACCEPT]):
        gs[S_PN], gs[S_PE] = wp[k, 0], wp[k, 1]
        k += 1
        gs[S_K] = k
        gs[S_DIST] = 0.0
        gs[S_YINT] = 0.0
        if k >= n_wp:
            gs[S_DONE] = 1.0
            return psi_c
    psi_los, alpha, d_e = path_errors(gs[S_PN], gs[S_PE], wp[k, 0], wp[k, 1], cn, ce)
    psi_d, yint_dot = heading_command(int(gp[G_LAW]), psi_los, alpha, d_e, psi_c, gs[S_DIST], gs[S_YINT], gp)
    gs[S_YINT] += dt * yint_dot
    gs[S_PSI_E] = wrap(psi_d - psi_c)
    gs[S_CT] = d_e
    gs[S_PSI_D] = psi_d
    return psi_d
