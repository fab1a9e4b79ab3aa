"""Vessel description: principal particulars in, Fossen's 3-DOF coefficients out.

A preset gives what a builder knows about the craft (length, beam, masses, demihull shape,
thruster rating, windage); :func:`derive_coefficients` turns that into the mass matrix
``M = M_RB + M_A``, linear damping ``D_L`` and quadratic damping ``D_NL`` of

    M nu_r_dot + C_RB(nu_r) nu_r + C_A(nu_r) nu_r + D(nu_r) nu_r = tau + tau_wind + tau_wave

with ``nu_r = [u_r, v_r, r]`` the velocity relative to the water (Fossen 2021, eq. 6.x and
Property 10.1). Each coefficient's derivation is in docs/vessel.md; the formulas below say
where it comes from:

- rigid body: m, Iz = m (k_zz L)^2 (radius of gyration as a fraction of length);
- surge added mass: Soeding's slender-body formula, X_udot = -2.7 rho nabla^(5/3) / L^2 per
  demihull;
- sway / yaw added mass and linear sway / yaw damping: Clarke, Gedling & Hine (1983)
  regressions applied to each demihull (draft T, beam b, block coefficient C_B), the linear
  damping evaluated at the cruise speed;
- the two demihulls at +-y_h from the centreline add to yaw: surge added mass and surge
  damping of each hull act at lever arm y_h;
- surge resistance: ITTC-57 friction with a form factor on the wetted surface (Denny-Mumford)
  plus appendage drag of the motor legs and the magnetometer mount, fitted by least squares
  to ``d1 u + d2 u|u|`` over the speed range;
- cross-flow drag (sway, yaw quadratic): a drag coefficient on the lateral area of the hulls,
  integrated along the length (strip theory).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from asvsim.errors import ScenarioError

GRAVITY_MPS2 = 9.81
RHO_FRESH_KGPM3 = 1000.0
RHO_AIR_KGPM3 = 1.225
NU_FRESH_M2PS = 1.14e-6  # kinematic viscosity of fresh water at 15 degC
KNOT_MPS = 0.514444
LBF_N = 4.4482216


@dataclass(frozen=True)
class VesselParams:
    """Principal particulars of a twin-hull ASV with two fixed thrusters.

    Every field is a physical quantity with its unit in the name; dimensionless empirical
    coefficients say so. Frames: body FRD; thrusters at +-y_thruster_m off the centreline,
    thrust along body x.
    """

    name: str
    length_m: float
    beam_m: float
    platform_mass_kg: float
    payload_mass_kg: float
    demihull_beam_m: float
    block_coefficient: float
    waterplane_coefficient: float
    hull_offset_m: float  # demihull centreline to vessel centreline
    gyration_zz_per_length: float  # k_zz / L
    gyration_xx_per_beam: float  # k_xx / B
    gyration_yy_per_length: float  # k_yy / L
    cg_height_above_waterline_m: float
    form_factor: float  # (1 + k) on ITTC-57 friction
    appendage_drag_area_m2: float  # sum of C_D * frontal area of legs, pods, sensor mount
    crossflow_drag_coefficient: float
    cruise_speed_mps: float
    # thrusters
    bollard_thrust_N: float  # per thruster, forward, full command
    reverse_thrust_ratio: float  # reverse bollard thrust / forward bollard thrust
    zero_thrust_speed_mps: float  # advance speed at which full-command thrust vanishes
    thruster_time_constant_s: float
    y_thruster_m: float
    bus_voltage_V: float
    bollard_current_A: float  # per thruster at full command, zero advance
    idle_current_A: float  # electronics per thruster when commanded
    torque_advance_ratio: float  # how much slower torque drops with advance than thrust
    # windage
    frontal_windage_m2: float
    lateral_windage_m2: float
    wind_cx: float
    wind_cy: float
    wind_cn: float
    # roll/pitch
    roll_damping_ratio: float
    pitch_damping_ratio: float
    water_density_kgpm3: float = RHO_FRESH_KGPM3
    description: str = ""

    @property
    def mass_kg(self) -> float:
        """Total displaced mass (platform plus payload)."""
        return self.platform_mass_kg + self.payload_mass_kg

    @property
    def displacement_m3(self) -> float:
        """Displaced volume of both demihulls."""
        return self.mass_kg / self.water_density_kgpm3

    @property
    def draft_m(self) -> float:
        """Draft from the displacement of one demihull: nabla/2 = C_B L b T."""
        return 0.5 * self.displacement_m3 / (self.block_coefficient * self.length_m * self.demihull_beam_m)

    def replace(self, **changes: float) -> VesselParams:
        """A copy with some particulars changed (ScenarioError for unknown names)."""
        names = {f.name for f in dataclasses.fields(self)}
        bad = sorted(set(changes) - names)
        if bad:
            raise ScenarioError(f"unknown vessel parameter(s) {', '.join(bad)}")
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class Coefficients:
    """Fossen 3-DOF coefficients derived from :class:`VesselParams` (SI units).

    Attributes
    ----------
    m, Iz : rigid-body mass (kg) and yaw inertia (kg m^2), x_g = 0.
    X_udot, Y_vdot, Y_rdot, N_vdot, N_rdot : added-mass derivatives (negative).
    X_u, Y_v, Y_r, N_v, N_r : linear damping derivatives (negative).
    X_uu, Y_vv, N_rr : quadratic damping (negative), force = X_uu |u| u etc.
    GM_T_m, GM_L_m : transverse and longitudinal metacentric heights.
    roll_period_s, pitch_period_s : natural periods of roll and pitch.
    """

    m: float
    Iz: float
    X_udot: float
    Y_vdot: float
    Y_rdot: float
    N_vdot: float
    N_rdot: float
    X_u: float
    Y_v: float
    Y_r: float
    N_v: float
    N_r: float
    X_uu: float
    Y_vv: float
    N_rr: float
    GM_T_m: float
    GM_L_m: float
    roll_period_s: float
    pitch_period_s: float
    extras: dict = field(default_factory=dict, compare=False)

    @property
    def M(self) -> np.ndarray:
        """System inertia matrix M = M_RB + M_A (3x3), symmetrised."""
        M_RB = np.diag([self.m, self.m, self.Iz])
        off = -0.5 * (self.Y_rdot + self.N_vdot)
        M_A = np.array([[-self.X_udot, 0, 0], [0, -self.Y_vdot, off], [0, off, -self.N_rdot]])
        return M_RB + M_A

    @property
    def D_linear(self) -> np.ndarray:
        """Linear damping matrix D_L (positive definite), D_L nu is the damping force."""
        return -np.array([[self.X_u, 0, 0], [0, self.Y_v, self.Y_r], [0, self.N_v, self.N_r]])

    def as_dict(self) -> dict:
        """Coefficients as a plain dict (JSON-safe)."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "extras"}
        d.update(self.extras)
        return d


def ittc57_friction(speed_mps: np.ndarray, length_m: float, nu_m2ps: float = NU_FRESH_M2PS) -> np.ndarray:
    """ITTC-1957 friction line C_F = 0.075 / (log10 Re - 2)^2, Re = U L / nu."""
    re = np.maximum(np.abs(speed_mps) * length_m / nu_m2ps, 1e4)
    return 0.075 / (np.log10(re) - 2.0) ** 2


def resistance_N(p: VesselParams, speed_mps: np.ndarray) -> np.ndarray:
    """Calm-water resistance of both hulls plus appendages at forward speed ``speed_mps``.

    R = 0.5 rho U^2 [(1 + k) C_F(U) S_wet + sum(C_D A)_appendages]; wave-making is neglected
    (Froude number about 0.15 at cruise).
    """
    T, L = p.draft_m, p.length_m
    s_wet = 2.0 * (1.7 * L * T + 0.5 * p.displacement_m3 / T)  # Denny-Mumford per demihull
    u = np.asarray(speed_mps, float)
    cf = ittc57_friction(u, L)
    return 0.5 * p.water_density_kgpm3 * u**2 * (p.form_factor * cf * s_wet + p.appendage_drag_area_m2)


def _clarke(p: VesselParams) -> dict[str, float]:
    """Clarke, Gedling & Hine (1983) linear derivatives for one demihull, dimensional."""
    L, T, b, cb = p.length_m, p.draft_m, p.demihull_beam_m, p.block_coefficient
    rho, U = p.water_density_kgpm3, p.cruise_speed_mps
    k = np.pi * (T / L) ** 2
    nd = {
        "Y_vdot": -k * (1 + 0.16 * cb * b / T - 5.1 * (b / L) ** 2),
        "Y_rdot": -k * (0.67 * b / L - 0.0033 * (b / T) ** 2),
        "N_vdot": -k * (1.1 * b / L - 0.041 * b / T),
        "N_rdot": -k * (1 / 12 + 0.017 * cb * b / T - 0.33 * b / L),
        "Y_v": -k * (1 + 0.4 * cb * b / T),
        "Y_r": -k * (-0.5 + 2.2 * b / L - 0.08 * b / T),
        "N_v": -k * (0.5 + 2.4 * T / L),
        "N_r": -k * (0.25 + 0.039 * b / T - 0.56 * b / L),
    }
    scale = {
        "Y_vdot": 0.5 * rho * L**3,
        "Y_rdot": 0.5 * rho * L**4,
        "N_vdot": 0.5 * rho * L**4,
        "N_rdot": 0.5 * rho * L**5,
        "Y_v": 0.5 * rho * L**2 * U,
        "Y_r": 0.5 * rho * L**3 * U,
        "N_v": 0.5 * rho * L**3 * U,
        "N_r": 0.5 * rho * L**4 * U,
    }
    return {name: float(v * scale[name]) for name, v in nd.items()}


def derive_coefficients(p: VesselParams) -> Coefficients:
    """Fossen 3-DOF coefficients of a twin-hull craft from its particulars (see module doc).

    Parameters
    ----------
    p : VesselParams
        The craft.

    Returns
    -------
    Coefficients
        M, D_L, D_NL entries and the hydrostatic roll/pitch quantities.
    """
    m, L, T = p.mass_kg, p.length_m, p.draft_m
    rho, yh = p.water_density_kgpm3, p.hull_offset_m
    nabla_hull = 0.5 * p.displacement_m3
    Iz = m * (p.gyration_zz_per_length * L) ** 2
    X_udot_hull = -2.7 * rho * nabla_hull ** (5.0 / 3.0) / L**2
    c = _clarke(p)
    # surge resistance curve fitted to d1 u + d2 u^2 over 0.1 .. 1.3 x cruise
    u = np.linspace(0.1, 1.3, 25) * p.cruise_speed_mps
    A = np.column_stack([u, u**2])
    (d1, d2), *_ = np.linalg.lstsq(A, resistance_N(p, u), rcond=None)
    d1, d2 = max(float(d1), 0.0), max(float(d2), 0.0)
    # cross-flow drag on the lateral area of both hulls (strip theory)
    cd = p.crossflow_drag_coefficient
    Y_vv = -0.5 * rho * cd * 2.0 * L * T
    int_x3 = 2.0 * (L / 2) ** 4 / 4.0  # integral of |x|^3 over the hull
    N_rr_cf = -0.5 * rho * cd * 2.0 * T * int_x3
    # each hull's surge drag at lever arm yh opposes yaw: u_hull = +-yh r
    N_r_hulls = -(yh**2) * d1  # two hulls, each carrying half of d1
    N_rr_hulls = -(yh**3) * d2  # two hulls, each carrying half of d2
    # hydrostatics of the twin hull
    Cw, b = p.waterplane_coefficient, p.demihull_beam_m
    I_T = 2.0 * Cw * (L * b**3 / 12.0 + L * b * yh**2)
    I_L = 2.0 * Cw * b * L**3 / 12.0
    BM_T, BM_L = I_T / p.displacement_m3, I_L / p.displacement_m3
    KB = T * (2.5 - p.block_coefficient / Cw) / 3.0  # centre of buoyancy above keel (Morrish)
    KG = T + p.cg_height_above_waterline_m
    GM_T, GM_L = KB + BM_T - KG, KB + BM_L - KG
    if GM_T <= 0 or GM_L <= 0:
        raise ScenarioError(f"vessel {p.name}: unstable hydrostatics (GM_T={GM_T:.3f} m)")
    k_xx, k_yy = p.gyration_xx_per_beam * p.beam_m, p.gyration_yy_per_length * L
    roll_T = 2 * np.pi * k_xx / np.sqrt(GRAVITY_MPS2 * GM_T)
    pitch_T = 2 * np.pi * k_yy / np.sqrt(GRAVITY_MPS2 * GM_L)
    return Coefficients(
        m=m,
        Iz=Iz,
        X_udot=2 * X_udot_hull,
        Y_vdot=2 * c["Y_vdot"],
        Y_rdot=2 * c["Y_rdot"],
        N_vdot=2 * c["N_vdot"],
        N_rdot=2 * c["N_rdot"] + 2 * yh**2 * X_udot_hull,
        X_u=-d1,
        Y_v=2 * c["Y_v"],
        Y_r=2 * c["Y_r"],
        N_v=2 * c["N_v"],
        N_r=2 * c["N_r"] + N_r_hulls,
        X_uu=-d2,
        Y_vv=Y_vv,
        N_rr=N_rr_cf + N_rr_hulls,
        GM_T_m=GM_T,
        GM_L_m=GM_L,
        roll_period_s=float(roll_T),
        pitch_period_s=float(pitch_T),
        extras={"draft_m": T, "resistance_at_cruise_N": float(resistance_N(p, p.cruise_speed_mps))},
    )


KRISO = VesselParams(
    name="kriso",
    description="3.65 m x 1.2 m survey catamaran, 210 kg + 125 kg payload, 2 x 80 lbf thrusters",
    length_m=3.65,
    beam_m=1.2,
    platform_mass_kg=210.0,
    payload_mass_kg=125.0,
    demihull_beam_m=0.30,
    block_coefficient=0.60,
    waterplane_coefficient=0.75,
    hull_offset_m=0.45,
    gyration_zz_per_length=0.28,
    gyration_xx_per_beam=0.40,
    gyration_yy_per_length=0.26,
    cg_height_above_waterline_m=0.25,
    form_factor=1.2,
    appendage_drag_area_m2=0.045,
    crossflow_drag_coefficient=0.9,
    cruise_speed_mps=1.5 * KNOT_MPS,
    bollard_thrust_N=80.0 * LBF_N,
    reverse_thrust_ratio=0.6,
    zero_thrust_speed_mps=1.12,
    thruster_time_constant_s=0.3,
    y_thruster_m=0.45,
    bus_voltage_V=24.0,
    bollard_current_A=56.0,
    idle_current_A=0.5,
    torque_advance_ratio=0.5,
    frontal_windage_m2=0.45,
    lateral_windage_m2=1.1,
    wind_cx=0.7,
    wind_cy=0.9,
    wind_cn=0.1,
    roll_damping_ratio=0.15,
    pitch_damping_ratio=0.2,
)

COMPACT = VesselParams(
    name="compact",
    description="about 2 m, 55 kg commercial-style survey catamaran with two small thrusters",
    length_m=2.0,
    beam_m=0.9,
    platform_mass_kg=45.0,
    payload_mass_kg=10.0,
    demihull_beam_m=0.22,
    block_coefficient=0.55,
    waterplane_coefficient=0.72,
    hull_offset_m=0.34,
    gyration_zz_per_length=0.28,
    gyration_xx_per_beam=0.40,
    gyration_yy_per_length=0.26,
    cg_height_above_waterline_m=0.15,
    form_factor=1.2,
    appendage_drag_area_m2=0.006,
    crossflow_drag_coefficient=0.9,
    cruise_speed_mps=1.0,
    bollard_thrust_N=50.0,
    reverse_thrust_ratio=0.6,
    zero_thrust_speed_mps=2.6,
    thruster_time_constant_s=0.15,
    y_thruster_m=0.34,
    bus_voltage_V=14.8,
    bollard_current_A=20.0,
    idle_current_A=0.2,
    torque_advance_ratio=0.5,
    frontal_windage_m2=0.12,
    lateral_windage_m2=0.3,
    wind_cx=0.7,
    wind_cy=0.9,
    wind_cn=0.1,
    roll_damping_ratio=0.15,
    pitch_damping_ratio=0.2,
)

PRESETS: dict[str, VesselParams] = {p.name: p for p in (KRISO, COMPACT)}


def get_preset(name: str) -> VesselParams:
    """The preset called ``name`` (ScenarioError listing the presets otherwise)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ScenarioError(
            f"unknown vessel preset {name!r}; allowed: {', '.join(sorted(PRESETS))}"
        ) from None
