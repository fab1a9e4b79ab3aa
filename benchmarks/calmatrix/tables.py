"""Output of the calibration matrix: the Markdown report, the CSV and the printed tables."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from asvsim.io import atomic_open
from calmatrix.runner import DIAGNOSTIC_METHODS, METRIC_KEYS, CaseResult
from calmatrix.targets import TargetCheck

TABLE_METRICS = (
    ("F_rmse_nT", "F RMSE (nT)", "{:.2f}"),
    ("F_rmse_offset_removed_nT", "F RMSE, mean removed (nT)", "{:.2f}"),
    ("vector_rmse_nT", "vector RMSE (nT)", "{:.1f}"),
    ("D_rmse_deg", "D RMSE (deg)", "{:.4f}"),
    ("I_rmse_deg", "I RMSE (deg)", "{:.4f}"),
    ("hard_iron_error_norm_nT", "hard-iron error |b_est - b| (nT)", "{:.1f}"),
)
CASE_COLUMNS = (
    ("varies", "varies", None),
    ("scenario", "scenario", None),
    ("wave_height_m", "wave H (m)", "{:.3f}"),
    ("roll_std_deg", "roll std (deg)", "{:.2f}"),
    ("pitch_std_deg", "pitch std (deg)", "{:.2f}"),
    ("tilt_std_deg", "tilt (deg)", "{:.2f}"),
    ("heading_coverage_deg", "heading cov. (deg)", "{:.0f}"),
    ("n_samples", "samples", "{:d}"),
    ("vector_floor_nT", "vector floor (nT)", "{:.1f}"),
    ("affine_vector_over_floor", "affine vector / floor", "{:.3f}"),
    ("anomaly_F_max_nT", "max abs(F - F_ref) (nT)", "{:.0f}"),
    ("interference_varying_rms_nT", "varying current field (nT)", "{:.0f}"),
)


def _fmt(fmt: str | None, v: Any) -> str:
    if fmt is None:
        return str(v)
    try:
        if isinstance(v, float) and math.isnan(v):
            return "-"
        return fmt.format(v)
    except (ValueError, TypeError):
        return str(v)


def _case_value(r: CaseResult, key: str) -> Any:
    if key == "varies":
        return r.case.varies
    if key == "scenario":
        return r.case.scenario
    if key == "affine_vector_over_floor":
        return r.metric("affine", "vector_rmse_nT") / r.info["vector_floor_nT"]
    return r.info.get(key, float("nan"))


def all_methods(results: Sequence[CaseResult]) -> list[str]:
    """Method names in first-seen order."""
    seen: list[str] = []
    for r in results:
        seen += [m for m in r.rows if m not in seen]
    return seen


def markdown_tables(results: Sequence[CaseResult]) -> str:
    """The case table and one case x method table per metric, as Markdown."""
    buf = io.StringIO()
    buf.write("| case | " + " | ".join(h for _, h, _ in CASE_COLUMNS) + " |\n")
    buf.write("|---" * (len(CASE_COLUMNS) + 1) + "|\n")
    for r in results:
        buf.write(
            f"| {r.case.name} | "
            + " | ".join(_fmt(f, _case_value(r, k)) for k, _, f in CASE_COLUMNS)
            + " |\n"
        )
    methods = all_methods(results)
    for key, title, fmt in TABLE_METRICS:
        buf.write(f"\n### {title}\n\n| case | " + " | ".join(methods) + " |\n")
        buf.write("|---" * (len(methods) + 1) + "|\n")
        for r in results:
            cells = []
            for m in methods:
                row = r.rows.get(m)
                if row is None:
                    cells.append("")
                elif row["status"] != "ok":
                    cells.append(row["status"])
                else:
                    cells.append(_fmt(fmt, row[key]))
            buf.write(f"| {r.case.name} | " + " | ".join(cells) + " |\n")
    return buf.getvalue()


def targets_markdown(checks: Sequence[TargetCheck]) -> str:
    """The target checks as a Markdown table."""
    buf = io.StringIO()
    buf.write("| target | case | measured | result |\n|---|---|---|---|\n")
    for c in checks:
        buf.write(f"| {c.target} | {c.case} | {c.measured} | {'PASS' if c.passed else '**MISS**'} |\n")
    return buf.getvalue()


def anomaly_diagnosis(results: Sequence[CaseResult]) -> str:
    """What the diagnostic rows say about the anomaly case (computed, not canned)."""
    lines = []
    for r in results:
        if r.case.anomaly_peak_nT <= 0:
            continue
        Fa = r.metric("affine", "F_rmse_nT")
        parts = [
            f"{m} {r.metric(m, 'F_rmse_nT'):.2f} nT (affine / {m} = {Fa / r.metric(m, 'F_rmse_nT'):.2f})"
            for m in ("joint", *DIAGNOSTIC_METHODS)
            if not math.isnan(r.metric(m, "F_rmse_nT"))
        ]
        lines.append(
            f"* {r.case.name}: affine {Fa:.2f} nT; " + "; ".join(parts) + ". `oracle-F` "
            "is affine against the reference adjusted by the TRUE total-field anomaly: what "
            "subtracting a perfect scalar map from the reference would reach (the "
            "perpendicular part of the anomaly vector stays in the fit at full weight, which "
            "joint's weights avoid); `joint-tight` shows how far the default stopping rule is "
            "from joint's own fixed point."
        )
    return "\n".join(lines) + ("\n" if lines else "")


def notes_markdown(results: Sequence[CaseResult]) -> str:
    """Refusals and joint iteration records."""
    lines = []
    for r in results:
        for m, row in r.rows.items():
            if row.get("note"):
                lines.append(f"* {r.case.name}, {m} ({row['status']}): {row['note']}")
    return "\n".join(lines) + "\n"


CSV_CASE_KEYS = (
    "wave_height_m",
    "roll_std_deg",
    "pitch_std_deg",
    "tilt_std_deg",
    "roll_mean_deg",
    "pitch_mean_deg",
    "heading_coverage_deg",
    "n_samples",
    "sensor_noise_nT",
    "attitude_floor_nT",
    "vector_floor_nT",
    "F_floor_nT",
    "anomaly_F_rms_nT",
    "anomaly_F_max_nT",
    "interference_rms_nT",
    "interference_varying_rms_nT",
)


def write_csv(path: Path, results: Sequence[CaseResult]) -> None:
    """One row per (case, method): case summary, metrics, status, fit time, note."""
    header = ["case", "varies", "scenario", "method", "status", *METRIC_KEYS, "fit_s", *CSV_CASE_KEYS, "note"]
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in results:
            for m, row in r.rows.items():
                w.writerow(
                    [
                        r.case.name,
                        r.case.varies,
                        r.case.scenario,
                        m,
                        row["status"],
                        *(row.get(k, "") for k in METRIC_KEYS),
                        row.get("fit_s", ""),
                        *(r.info.get(k, "") for k in CSV_CASE_KEYS),
                        row.get("note", ""),
                    ]
                )


def write_markdown(
    path: Path,
    results: Sequence[CaseResult],
    checks: Sequence[TargetCheck],
    meta: dict[str, Any],
    command: str,
) -> None:
    """The report: setup, case table, metric tables, targets, notes."""
    text = [
        "# Calibration benchmark matrix\n",
        f"Generated by `{command}` (benchmarks/calibration_matrix.py; see its docstring for the",
        "cases, the vector floor and the targets). Every case is an asvsim survey "
        f"(run_mission, seed {meta.get('seed', '-')}, at most {meta['duration_s']:g} s), varying one "
        "thing from the baseline: "
        "racetrack (full heading circle), quiet site, 5 nT sensor noise, FOG noise "
        "[0.01, 0.01, 0.05] deg without bias, 1 deg misalignment, no current interference, "
        "waves for 3 deg of tilt. The reference is the core field at the origin "
        "(truth.json `reference_ned_nT`).\n",
    ]
    if meta.get("joint_note"):
        text.append(f"**Note:** {meta['joint_note']}\n")
    search = [f"* tilt {t:g} deg: " + "; ".join(notes) for t, notes in meta.get("tilt_search", {}).items()]
    text += [
        "## Wave heights for the tilt levels\n",
        "\n".join(search) + "\n",
        "## Cases\n",
        markdown_tables(results),
        "\n## Targets (issue 4)\n",
        targets_markdown(checks),
        "\n## Anomaly case diagnosis\n",
        anomaly_diagnosis(results),
        "\n## Notes\n",
        notes_markdown(results),
    ]
    with atomic_open(path, "w") as fh:
        fh.write("\n".join(text))


def print_tables(results: Sequence[CaseResult], echo: Callable[[str], None] = print) -> None:
    """Plain-text case x method tables for F, vector, D, I."""
    methods = all_methods(results)
    for key, title, fmt in TABLE_METRICS:
        echo(f"\n{title}")
        echo(f"{'case':<28}" + "".join(f"{m:>20}" for m in methods))
        for r in results:
            cells = []
            for m in methods:
                row = r.rows.get(m, {"status": ""})
                cells.append(_fmt(fmt, row[key]) if row["status"] == "ok" else row["status"])
            echo(f"{r.case.name:<28}" + "".join(f"{c:>20}" for c in cells))
