"""The survey report: what the runs, calibrations and maps found, as Markdown and HTML.

:func:`collect` reads run folders as ``asvsim run`` writes them, each optionally with
``calibration/<method>/`` sub-folders as ``asvsim calibrate`` writes them, plus map folders as
``asvsim map`` writes them. :func:`write_report` renders ``report.md`` (figures linked) and
``report.html`` (figures embedded as base64 PNG, one self-contained file), and draws each map's
total-field anomaly (``anomaly_nT`` of map.nc: F minus the core model) into ``figures/``.
"""

from __future__ import annotations

import base64
import html
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from asvsim.errors import ReportError
from asvsim.io import atomic_open

RUN_FIGURES = (
    ("trajectory.png", "Plan and track"),
    ("tracking_errors.png", "Heading and cross-track error"),
    ("mag_components.png", "Raw magnetometer components (body axes)"),
    ("mag_ned_raw.png", "Raw readings rotated to NED with the logged attitude, against the reference"),
    ("mag_body_scatter.png", "Raw readings in the body frame"),
)
CAL_FIGURES = (
    ("body_scatter.png", "Body frame: raw, calibrated and reference (calibration sphere)"),
    ("components.png", "Calibrated components against the reference"),
    ("ned_scatter.png", "NED field before and after"),
)
MAP_FIGURES = (
    ("track_map.png", "Sparse track map (UTM)"),
    ("map.png", "Interpolated map and its standard deviation"),
)
CAL_PARAMS = {
    "2d": ("a_nT", "b_nT", "theta_deg", "c_nT", "phi_deg", "H_ref_nT"),
    "3d": ("a_prime_nT", "b_prime_nT", "theta_prime_deg", "alpha_deg", "R_ref_nT", "R", "t_nT"),
}
ERROR_KEYS = (
    "F_rmse_nT",
    "F_rmse_offset_removed_nT",
    "vector_rmse_nT",
    "north_rmse_nT",
    "east_rmse_nT",
    "down_rmse_nT",
    "D_rmse_deg",
    "I_rmse_deg",
    "hard_iron_error_norm_nT",
    "matrix_error",
)


@dataclass
class RunEntry:
    """One run folder and what was found in it."""

    name: str
    path: Path
    metrics: dict
    calibrations: dict = field(default_factory=dict)  # method -> (calibration.json, metrics.json or {}, path)
    refused: dict = field(default_factory=dict)  # method -> the reason the method refused the log


def _json(path: Path) -> dict:
    """The JSON object in ``path`` ({} when absent); ReportError, one line, when it is not one."""
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError:
        raise ReportError(f"{path}: not UTF-8 text (binary data?), expected JSON") from None
    except json.JSONDecodeError as exc:
        raise ReportError(f"{path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict):
        raise ReportError(f"{path}: expected a JSON object, found a {type(data).__name__}")
    return data


def _folder(d: str | os.PathLike, kind: str) -> Path:
    p = Path(d)
    if not p.exists():
        raise ReportError(f"{p}: no such folder; pass folders written by asvsim {kind}")
    if not p.is_dir():
        raise ReportError(f"{p}: is a file, expected a folder written by asvsim {kind}")
    return p


def collect(run_dirs: list[str | os.PathLike]) -> list[RunEntry]:
    """Read every run folder (ReportError for one that is not an ``asvsim run`` output)."""
    runs = []
    for d in run_dirs:
        p = _folder(d, "run")
        if not (p / "metrics.json").is_file():
            raise ReportError(f"{p}: not a run folder (no metrics.json); pass folders written by asvsim run")
        entry = RunEntry(p.name, p, _json(p / "metrics.json"))
        cal_root = p / "calibration"
        if cal_root.is_dir():
            for m in sorted(cal_root.iterdir()):
                if (m / "calibration.json").is_file():
                    entry.calibrations[m.name] = (_json(m / "calibration.json"), _json(m / "metrics.json"), m)
                elif (m / "refused.json").is_file():
                    entry.refused[m.name] = str(_json(m / "refused.json").get("reason", "refused"))
        runs.append(entry)
    return runs


def collect_maps(map_dirs: list[str | os.PathLike]) -> list[Path]:
    """The map folders, checked (ReportError for one that is not an ``asvsim map`` output)."""
    maps = [_folder(m, "map") for m in map_dirs]
    for m in maps:
        if not (m / "map_metrics.json").is_file():
            raise ReportError(
                f"{m}: not a map folder (no map_metrics.json); pass folders written by asvsim map"
            )
        _json(m / "map_metrics.json")  # a corrupt file is named now, not as a traceback later
    return maps


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return str(v)


def _table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(_fmt(c) for c in r) + " |" for r in rows]
    return out + [""]


def _method_params(cal: dict, method: str) -> dict:
    mp = cal.get("method_parameters", {})
    keys = CAL_PARAMS.get(method)
    return {k: mp[k] for k in keys if k in mp} if keys else {"hard_iron_nT": cal.get("hard_iron_nT")}


def _processing_rows(runs: list[RunEntry]) -> list[list]:
    """One row per calibration that recorded a diurnal correction or an anomaly."""
    rows = []
    for r in runs:
        for m, (cal, _met, _path) in r.calibrations.items():
            d, a = cal.get("diurnal") or {}, cal.get("anomaly") or {}
            if not d and not a:
                continue
            rows.append(
                [
                    r.name,
                    m,
                    f"{d.get('mode', '-')} ({d.get('format', '-')})" if d else "none",
                    f"{d['level_F_nT']:.1f}" if isinstance(d.get("level_F_nT"), float) else "-",
                    d.get("level_source", "-"),
                    d.get("variation_range_nT", "-"),
                    d.get("variation_rms_nT", "-"),
                    a.get("core_model", "-"),
                    a.get("anomaly_mean_nT", "-"),
                    a.get("anomaly_range_nT", "-"),
                ]
            )
    return rows


def markdown(
    runs: list[RunEntry],
    maps: list[Path],
    title: str = "asvsim survey report",
    anomaly_figures: dict[str, Path] | None = None,
) -> tuple[str, list[Path]]:
    """The report as Markdown and the list of figure files it shows (relative links kept absolute).

    ``anomaly_figures`` maps a map folder's name to its anomaly figure (:func:`write_report`
    draws them)."""
    lines = [f"# {title}", ""]
    figs: list[Path] = []
    lines += ["## Runs", ""]
    rows = [
        [
            r.name,
            r.metrics.get("duration_s"),
            r.metrics.get("magnetometer_samples", "-"),
            r.metrics.get("distance_m"),
            r.metrics.get("heading_rmse_deg"),
            r.metrics.get("cross_track_rmse_m"),
            r.metrics.get("nav_position_rmse_m", "-"),
            r.metrics.get("energy_Wh"),
        ]
        for r in runs
    ]
    lines += _table(
        [
            "run",
            "duration [s]",
            "samples",
            "track length [m]",
            "heading RMSE [deg]",
            "cross-track RMSE [m]",
            "nav position RMSE [m]",
            "energy [Wh]",
        ],
        rows,
    )
    methods = sorted({m for r in runs for m in (*r.calibrations, *r.refused)})
    if methods:
        lines += ["## Calibration errors against truth", ""]

        def cell(r: RunEntry, m: str, key: str):
            if m in r.calibrations:
                return r.calibrations[m][1].get(key, "-")
            return "refused" if m in r.refused else "-"

        for key in ERROR_KEYS:
            rows = [[r.name] + [cell(r, m, key) for m in methods] for r in runs]
            if any(c not in ("-", "refused") for row in rows for c in row[1:]):
                lines += [f"**{key}**", ""] + _table(["run"] + methods, rows)
        refusals = [[r.name, m, reason] for r in runs for m, reason in r.refused.items()]
        if refusals:
            lines += ["**Methods that refused a log** (the data cannot support them)", ""]
            lines += _table(["run", "method", "reason"], refusals)
    proc = _processing_rows(runs)
    if proc:
        lines += ["## Diurnal correction and anomaly", ""]
        lines += [
            "The base station's variation removed from F (dF = F_base(t) - level; docs/diurnal.md) and "
            "the anomaly F - F_core of the core model at each sample.",
            "",
        ]
        lines += _table(
            ["run", "method", "correction", "base level F [nT]", "level", "dF range [nT]", "dF RMS [nT]",
             "core model", "anomaly mean [nT]", "anomaly range [nT]"],
            proc,
        )  # fmt: skip
    for r in runs:
        lines += [f"## {r.name}", ""]
        for fname, caption in RUN_FIGURES:
            f = r.path / "figures" / fname
            if f.is_file():
                figs.append(f)
                lines += [f"![{caption}]({f})", f"*{caption}*", ""]
        for m, (cal, _met, path) in r.calibrations.items():
            lines += [f"### {r.name}: {m} calibration", ""]
            params = _method_params(cal, m)
            lines += _table(["parameter", "value"], [[k, v] for k, v in params.items()])
            diag = cal.get("diagnostics", {})
            dkeys = [
                k
                for k in (
                    "heading_coverage_deg",
                    "roll_std_deg",
                    "pitch_std_deg",
                    "condition_number",
                    "residual_F_rms_nT",
                    "residual_vector_rms_nT",
                )
                if k in diag
            ]
            if dkeys:
                lines += _table(["diagnostic", "value"], [[k, diag[k]] for k in dkeys])
            for w in diag.get("warnings", []):
                lines += [f"> warning: {w}", ""]
            for fname, caption in CAL_FIGURES:
                f = path / "figures" / fname
                if f.is_file():
                    figs.append(f)
                    lines += [f"![{caption}]({f})", f"*{r.name}, {m}: {caption}*", ""]
    if maps:
        lines += ["## Maps", ""]
        rows = []
        for mp in maps:
            met = _json(mp / "map_metrics.json")
            truth = met.get("truth", {}) or {}
            f = truth.get("F_nT", {}) if isinstance(truth.get("F_nT"), dict) else {}
            rows.append(
                [
                    mp.name,
                    met.get("method", "-"),
                    met.get("n_samples", "-"),
                    f.get("rmse_nT", "-"),
                    f.get("mae_nT", "-"),
                    truth.get("coverage_68", "-"),
                    truth.get("coverage_95", "-"),
                ]
            )
        lines += _table(
            [
                "map",
                "method",
                "samples",
                "F RMSE vs truth [nT]",
                "F MAE [nT]",
                "68 % coverage",
                "95 % coverage",
            ],
            rows,
        )
        for mp in maps:
            for fname, caption in MAP_FIGURES:
                f = mp / "figures" / fname
                if f.is_file():
                    figs.append(f)
                    lines += [f"![{caption}]({f})", f"*{mp.name}: {caption}*", ""]
            f = (anomaly_figures or {}).get(mp.name)
            if f is not None and Path(f).is_file():
                caption = "Total-field anomaly: F minus the core model (after the diurnal correction)"
                figs.append(Path(f))
                lines += [f"![{caption}]({f})", f"*{mp.name}: {caption}*", ""]
    return "\n".join(lines) + "\n", figs


def _html(md: str) -> str:
    """A small Markdown-to-HTML rendering for the report's own constructs (headings, tables,
    images embedded as base64, emphasis lines, quotes)."""
    out = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>asvsim report</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
        "table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #bbb;padding:2px 6px;"
        "font-size:13px}img{max-width:100%}blockquote{color:#a40}</style></head><body>",
    ]
    in_table = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not in_table:
                out.append("<table>")
                in_table = True
                out.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cells) + "</tr>")
            else:
                out.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            out.append(f"<h{level}>{html.escape(line[level:].strip())}</h{level}>")
        elif line.startswith("!["):
            cap, src = line[2:].split("](", 1)
            data = base64.b64encode(Path(src.rstrip(")")).read_bytes()).decode()
            out.append(f"<img alt='{html.escape(cap)}' src='data:image/png;base64,{data}'>")
        elif line.startswith("> "):
            out.append(f"<blockquote>{html.escape(line[2:])}</blockquote>")
        elif line.startswith("*") and line.endswith("*"):
            out.append(f"<p><em>{html.escape(line.strip('*'))}</em></p>")
        elif line.strip():
            out.append(f"<p>{html.escape(line)}</p>")
    if in_table:
        out.append("</table>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def anomaly_figures(maps: list[Path], fig_dir: Path) -> dict[str, Path]:
    """Draw the anomaly map of every map folder holding a map.nc with ``anomaly_nT`` into
    ``fig_dir/anomaly_<map>.png``; returns ``{map name: figure path}``."""
    out = {}
    for mp in maps:
        if not (mp / "map.nc").is_file():
            continue
        from asvsim.data import read_grid
        from asvsim.mapping.figures import anomaly_figure

        ds = read_grid(mp / "map.nc")
        if "anomaly_nT" not in ds or "mask" not in ds:
            continue
        path = fig_dir / f"anomaly_{mp.name}.png"
        anomaly_figure(path, ds)
        out[mp.name] = path
    return out


def write_report(run_dirs: list, map_dirs: list, out_dir: str | os.PathLike) -> list[Path]:
    """Write ``report.md`` and ``report.html`` (and the maps' anomaly figures under
    ``figures/``) into ``out_dir``; returns the paths of the report files."""
    runs = collect(run_dirs)
    maps = collect_maps(map_dirs)
    out = Path(out_dir)
    anomaly = anomaly_figures(maps, out / "figures")
    md, _ = markdown(runs, maps, anomaly_figures=anomaly)
    with atomic_open(out / "report.md") as f:
        f.write(md)
    with atomic_open(out / "report.html") as f:
        f.write(_html(md))
    return [out / "report.md", out / "report.html"]
