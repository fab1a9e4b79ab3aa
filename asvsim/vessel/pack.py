"""Pack a vessel's coefficients into the flat parameter row the kernels read."""

from __future__ import annotations

import numpy as np

from asvsim.vessel import layout as L
from asvsim.vessel.params import RHO_AIR_KGPM3, Coefficients, VesselParams, derive_coefficients


def pack_vessel(p: VesselParams, coeffs: Coefficients | None = None) -> np.ndarray:
    """The (NP,) float64 parameter row of vessel ``p`` (layout in :mod:`asvsim.vessel.layout`)."""
    c = coeffs or derive_coefficients(p)
    pv = np.zeros(L.NP)
    pv[L.P_MI00 : L.P_MI22 + 1] = np.linalg.inv(c.M).ravel()
    pv[L.P_M] = c.m
    pv[L.P_XUD] = c.X_udot
    pv[L.P_YVD] = c.Y_vdot
    pv[L.P_YRD] = 0.5 * (c.Y_rdot + c.N_vdot)
    pv[L.P_XU], pv[L.P_YV], pv[L.P_YR], pv[L.P_NV], pv[L.P_NR] = c.X_u, c.Y_v, c.Y_r, c.N_v, c.N_r
    pv[L.P_XUU], pv[L.P_YVV], pv[L.P_NRR] = c.X_uu, c.Y_vv, c.N_rr
    pv[L.P_TB] = p.bollard_thrust_N
    pv[L.P_REV] = p.reverse_thrust_ratio
    pv[L.P_V0] = p.zero_thrust_speed_mps
    pv[L.P_TAU] = p.thruster_time_constant_s
    pv[L.P_YT] = p.y_thruster_m
    pv[L.P_VBUS] = p.bus_voltage_V
    pv[L.P_IB] = p.bollard_current_A
    pv[L.P_IIDLE] = p.idle_current_A
    pv[L.P_KQ] = p.torque_advance_ratio
    q = 0.5 * RHO_AIR_KGPM3
    pv[L.P_WX] = q * p.frontal_windage_m2 * p.wind_cx
    pv[L.P_WY] = q * p.lateral_windage_m2 * p.wind_cy
    pv[L.P_WN] = q * p.lateral_windage_m2 * p.length_m * p.wind_cn
    return pv
