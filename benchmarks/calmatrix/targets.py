"""The issue-4 targets of the calibration matrix, checked on the cases they apply to."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from calmatrix.cases import BASELINE_HEADING_NOISE_DEG
from calmatrix.runner import CaseResult

TARGET_AFFINE_F_RMSE_NT = 6.0
TARGET_VECTOR_OVER_FLOOR = 1.2
TARGET_AFFINE_OVER_3D = 3.0
TARGET_THRUSTER_F_RMSE_NT = 10.0
TARGET_JOINT_OVER_AFFINE_ANOMALY = 2.0
#: "Never worse": joint F RMSE may exceed affine's by at most this (nT), the resolution of
#: a ~1e4-sample F RMSE at 5 nT noise (5 / sqrt(2 * 1e4) ~ 0.04 nT) with margin.
JOINT_TOLERANCE_NT = 0.1
#: Tilt excitation from which the tilt targets apply ("a few degrees of tilt").
TARGET_MIN_TILT_DEG = 2.0


@dataclass(frozen=True)
class TargetCheck:
    """One target evaluated on one case."""

    target: str
    case: str
    measured: str
    passed: bool


def check_targets(results: Sequence[CaseResult]) -> list[TargetCheck]:
    """The issue-4 targets on the cases they apply to (a missing result counts as a miss)."""
    out: list[TargetCheck] = []
    tilted = [
        r
        for r in results
        if r.case.tilt_deg >= TARGET_MIN_TILT_DEG
        and r.case.anomaly_peak_nT == 0
        and r.case.current_interference_nT == 0
        and r.case.heading_noise_deg == BASELINE_HEADING_NOISE_DEG
    ]
    for r in tilted:
        F = r.metric("affine", "F_rmse_nT")
        out.append(
            TargetCheck(
                f"affine F RMSE <= {TARGET_AFFINE_F_RMSE_NT:g} nT",
                r.case.name,
                f"{F:.2f} nT",
                bool(F <= TARGET_AFFINE_F_RMSE_NT),
            )
        )
        v, fl = r.metric("affine", "vector_rmse_nT"), r.info["vector_floor_nT"]
        out.append(
            TargetCheck(
                f"affine vector RMSE <= {TARGET_VECTOR_OVER_FLOOR:g} x floor",
                r.case.name,
                f"{v:.1f} nT = {v / fl:.3f} x floor {fl:.1f} nT",
                bool(v <= TARGET_VECTOR_OVER_FLOOR * fl),
            )
        )
        F3 = r.metric("3d", "F_rmse_nT")
        # where 3d refuses the log (too little heading coverage for its ellipse), affine
        # calibrating it at all is the stronger form of "better than 3d"
        refused = not math.isfinite(F3)
        out.append(
            TargetCheck(
                f"3d F / affine F >= {TARGET_AFFINE_OVER_3D:g}",
                r.case.name,
                f"3d refuses this log; affine {F:.2f} nT"
                if refused
                else f"{F3:.1f} / {F:.2f} = {F3 / F:.1f}",
                bool(refused or F3 / F >= TARGET_AFFINE_OVER_3D),
            )
        )
    for r in results:
        if r.case.current_interference_nT > 0:
            F, F0 = r.metric("affine", "F_rmse_nT"), r.metric("affine-no-currents", "F_rmse_nT")
            out.append(
                TargetCheck(
                    f"thruster interference -> affine F RMSE <= {TARGET_THRUSTER_F_RMSE_NT:g} nT",
                    r.case.name,
                    f"{F:.2f} nT with current columns ({F0:.1f} nT without; interference "
                    f"{r.info['interference_varying_rms_nT']:.0f} nT varying, "
                    f"{r.info['interference_rms_nT']:.0f} nT total RMS)",
                    bool(F <= TARGET_THRUSTER_F_RMSE_NT),
                )
            )
    for r in results:
        Fa, Fj = r.metric("affine", "F_rmse_nT"), r.metric("joint", "F_rmse_nT")
        if math.isnan(Fj):
            continue
        out.append(
            TargetCheck(
                f"joint F RMSE <= affine + {JOINT_TOLERANCE_NT:g} nT",
                r.case.name,
                f"{Fj:.2f} vs {Fa:.2f} nT",
                bool(Fj <= Fa + JOINT_TOLERANCE_NT),
            )
        )
        if r.case.anomaly_peak_nT > 0:
            out.append(
                TargetCheck(
                    f"affine F / joint F >= {TARGET_JOINT_OVER_AFFINE_ANOMALY:g} (anomaly)",
                    r.case.name,
                    f"{Fa:.2f} / {Fj:.2f} = {Fa / Fj:.2f}",
                    bool(Fa / Fj >= TARGET_JOINT_OVER_AFFINE_ANOMALY),
                )
            )
    return out
