"""Index layout of the flat per-vessel arrays the numba kernels work on.

The kernels take ``(N, k)`` float64 arrays, one row per vessel; these constants name the
columns so the kernels read like the equations. Build the arrays with
:func:`asvsim.vessel.pack.pack_vessel` rather than by hand.
"""

# state x: position, heading, velocity relative to water, lagged thruster commands, energy
X_N, X_E, X_PSI, X_U, X_V, X_R, X_CP, X_CS, X_EJ = range(9)
NX = 9

# vessel parameters pv
(
    P_MI00, P_MI01, P_MI02, P_MI10, P_MI11, P_MI12, P_MI20, P_MI21, P_MI22,  # M^-1
    P_M, P_XUD, P_YVD, P_YRD,  # m, X_udot, Y_vdot, (Y_rdot + N_vdot)/2
    P_XU, P_YV, P_YR, P_NV, P_NR, P_XUU, P_YVV, P_NRR,  # damping
    P_TB, P_REV, P_V0, P_TAU, P_YT, P_VBUS, P_IB, P_IIDLE, P_KQ,  # thrusters
    P_WX, P_WY, P_WN,  # wind: 0.5 rho_a A c per axis (N per (m/s)^2; N m per (m/s)^2)
) = range(33)  # fmt: skip
NP = 33
