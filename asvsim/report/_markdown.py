"""The report's Markdown: a summary a reader can act on first, then the compact tables, then
every run's details folded away.

Order: the headline figures (the best calibration per track, each map's F error against
truth and its interval coverage, the crossover levelling), the final map with its standard
deviation (and its error against truth where the map folder has that figure), one table of
the calibrations' F RMSE (method x track); then the runs, the diurnal correction and anomaly,
the maps; then one ``<details>`` block per track (figures, parameters, diagnostics) and one
holding every error metric. Links to figures are relative to the report's folder, so the
folder can be moved or shared as a whole with the run and map folders beside it.
"""

from __future__ import annotations

import os
from pathlib import Path

from asvsim.mapping.workflow import ERROR_FIGURE
from asvsim.report._collect import RunEntry, read_json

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


#: The metric that ranks calibrations in the summary (attitude-independent, what a map uses).
SUMMARY_KEY = "F_rmse_nT"
#: The map error that ranks maps: the RMSE against truth with the survey's common level removed.
#: No calibration against a core model and no crossover observes that level (the calibration
#: takes the mean anomaly under the track into its hard iron), so it is shared by every map of
#: the same samples and says nothing of the gridder; the plain RMSE is shown beside it.
RANK_KEY = "rmse_offset_removed_nT"
#: Caption of the map folder's error-against-truth figure (asvsim.mapping.workflow.ERROR_FIGURE).
MAP_ERROR_CAPTION = "Map error against the truth grid"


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


def _link(f: Path, base_dir: Path | None) -> str:
    """The figure's path as the report links it: relative to ``base_dir`` when given."""
    return os.path.relpath(f, base_dir) if base_dir is not None else str(f)


def _figure(lines: list[str], figs: list[Path], f: Path, caption: str, base_dir: Path | None) -> None:
    if f.is_file():
        figs.append(f)
        lines += [f"![{caption}]({_link(f, base_dir)})", f"*{caption}*", ""]


def _map_rows(maps: list[Path]) -> list[tuple[Path, dict]]:
    """(folder, map_metrics.json) of every map, best F RMSE against truth first."""
    rows = [(mp, read_json(mp / "map_metrics.json")) for mp in maps]

    def rmse(item):
        f = ((item[1].get("truth") or {}).get("F_nT")) or {}
        if not isinstance(f, dict):
            return float("inf")
        v = f.get(RANK_KEY, f.get("rmse_nT"))
        return v if isinstance(v, (int, float)) else float("inf")

    return sorted(rows, key=rmse)


def _truth_F(met: dict) -> dict:
    f = (met.get("truth") or {}).get("F_nT")
    return f if isinstance(f, dict) else {}


def _map_score(name: str, f: dict) -> str:
    """``name RMSE nT (plain RMSE)``: the level-removed RMSE first when the metrics have it."""
    plain = _fmt(f.get("rmse_nT", "-"))
    return f"{name} {_fmt(f[RANK_KEY])} nT ({plain})" if RANK_KEY in f else f"{name} {plain} nT"


def _coverage(met: dict, level: str) -> object:
    """A map's interval coverage against truth (recorded under F_nT, or at the top in old files)."""
    truth = met.get("truth") or {}
    return _truth_F(met).get(f"coverage_{level}", truth.get(f"coverage_{level}", "-"))


def _best_calibrations(runs: list[RunEntry]) -> list[list]:
    rows = []
    for r in runs:
        scored = [
            (met[SUMMARY_KEY], m, met)
            for m, (_cal, met, _p) in r.calibrations.items()
            if isinstance(met.get(SUMMARY_KEY), (int, float))
        ]
        if not scored:
            continue
        v, m, met = min(scored, key=lambda t: t[0])
        rows.append([r.name, m, v, met.get("D_rmse_deg", "-"), met.get("I_rmse_deg", "-")])
    return rows


def _summary(runs, map_rows, anomaly_figures, base_dir, lines, figs) -> None:
    lines += ["## Summary", ""]
    if map_rows:
        mp, met = map_rows[0]
        f = _truth_F(met)
        others = ", ".join(_map_score(m.name, _truth_F(x)) for m, x in map_rows[1:])
        lev = met.get("leveling") or {}
        text = f"**Map.** The best map is **{mp.name}** ({met.get('method', '-')}, "
        text += f"{met.get('n_samples', '-')} samples)"
        if f:
            text += (
                f": F RMSE against truth **{_fmt(f.get(RANK_KEY, '-'))} nT** with the survey's common level "
                f"removed ({_fmt(f.get('rmse_nT'))} nT with it: a bias of {_fmt(f.get('bias_nT', '-'))} nT "
                "that no calibration or crossover observes), 95 % interval coverage "
                f"{_fmt(f.get('coverage_95_offset_removed', '-'))} ({_fmt(_coverage(met, '95'))} with the "
                f"level), 68 % {_fmt(f.get('coverage_68_offset_removed', '-'))} "
                f"({_fmt(_coverage(met, '68'))})"
            )
        text += f"; the other maps: {others}." if others else "."
        lines += [text, ""]
        steps = met.get("crossover_rms_nT")
        if isinstance(steps, dict) and steps:
            chain = " -> ".join(f"{k} {_fmt(v)}" for k, v in steps.items())
            lines += [f"**Levelling.** Crossover RMS by step [nT]: {chain}.", ""]
        elif isinstance(lev.get("crossover_rms_before_nT"), (int, float)):  # maps of earlier versions
            lines += [
                f"**Levelling.** Crossover RMS {_fmt(lev['crossover_rms_before_nT'])} nT before, "
                f"{_fmt(lev.get('crossover_rms_after_nT', '-'))} nT after.",
                "",
            ]
    best = _best_calibrations(runs)
    if best:
        lines += ["**Calibration.** The best method per track, by F RMSE against truth:", ""]
        lines += _table(["run", "best method", "F RMSE [nT]", "D RMSE [deg]", "I RMSE [deg]"], best)
    if map_rows:
        mp, _met = map_rows[0]
        _figure(
            lines,
            figs,
            mp / "figures" / "map.png",
            f"{mp.name}: the map and its standard deviation",
            base_dir,
        )
        _figure(lines, figs, mp / "figures" / ERROR_FIGURE, f"{mp.name}: {MAP_ERROR_CAPTION}", base_dir)
        f = (anomaly_figures or {}).get(mp.name)
        if f is not None:
            _figure(
                lines, figs, Path(f), f"{mp.name}: total-field anomaly (F minus the core model)", base_dir
            )


def _qc_section(qc_reports: list[tuple[str, dict]], lines: list[str]) -> None:
    """Quality control (qc.json of ``asvsim qc``; docs/processing.md gives each test)."""
    lines += ["## Quality control", ""]
    rows = []
    for name, q in qc_reports:
        x, sp, d = q.get("crossovers") or {}, q.get("spikes") or {}, q.get("diurnal") or {}
        flagged = sum(1 for r in q.get("lines", []) if r.get("noise_flag"))
        rows.append(
            [name, q.get("noise_nT", "-"), q.get("normalised_d4_nT", "-"), sp.get("count", "-"),
             f"{len(q.get('lines', []))} ({flagged} flagged)", x.get("count", "-"),
             x.get("rms_before_nT", "-"),
             x.get("rms_after_nT", "-"), x.get("noise_floor_nT", "-"), x.get("level", "-"),
             d.get("max_departure_nT", "-"), q.get("minimum_detectable_anomaly_nT", "-")]
        )  # fmt: skip
    lines += _table(
        ["survey", "noise [nT]", "d4/16 std [nT]", "spikes", "lines", "crossovers", "RMS before [nT]",
         "RMS after [nT]", "noise floor [nT]", "levelling", "diurnal chord [nT]", "min. detectable [nT]"],
        rows,
    )  # fmt: skip
    for name, q in qc_reports:
        table = (q.get("heading_error") or {}).get("table") or []
        if table:
            lines += [
                f"**{name}: heading error** "
                f"(peak to peak {_fmt(q['heading_error'].get('peak_to_peak_nT'))} nT)",
                "",
            ]
            lines += _table(["heading [deg]", "error [nT]", "lines"],
                            [[r["heading_deg"], r["error_nT"], r["lines"]] for r in table])  # fmt: skip


def _cal_cell(r: RunEntry, m: str, key: str):
    if m in r.calibrations:
        return r.calibrations[m][1].get(key, "-")
    return "refused" if m in r.refused else "-"


def _run_details(r: RunEntry, base_dir, lines, figs) -> None:
    lines += [
        "<details>",
        f"<summary>{r.name}: figures, calibration parameters and diagnostics</summary>",
        "",
    ]
    lines += [f"### {r.name}", ""]
    for fname, caption in RUN_FIGURES:
        _figure(lines, figs, r.path / "figures" / fname, f"{r.name}: {caption}", base_dir)
    for m, (cal, _met, path) in r.calibrations.items():
        lines += [f"#### {r.name}: {m} calibration", ""]
        lines += _table(["parameter", "value"], [[k, v] for k, v in _method_params(cal, m).items()])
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
            _figure(lines, figs, path / "figures" / fname, f"{r.name}, {m}: {caption}", base_dir)
    lines += ["</details>", ""]


def markdown(
    runs: list[RunEntry],
    maps: list[Path],
    title: str = "asvsim survey report",
    anomaly_figures: dict[str, Path] | None = None,
    base_dir: str | os.PathLike | None = None,
    qc_reports: list[tuple[str, dict]] | None = None,
) -> tuple[str, list[Path]]:
    """The report as Markdown and the list of figure files it shows.

    Parameters
    ----------
    runs, maps : the collected run entries and map folders (:mod:`asvsim.report._collect`).
    title : the report's heading.
    anomaly_figures : map folder name -> its anomaly figure (drawn by ``write_report``).
    base_dir : the folder the report is written in: figure links are relative to it (absolute
        paths when None).
    qc_reports : (name, qc.json contents) of each quality-control folder.
    """
    base = Path(base_dir) if base_dir is not None else None
    lines = [f"# {title}", ""]
    figs: list[Path] = []
    map_rows = _map_rows(maps)
    _summary(runs, map_rows, anomaly_figures, base, lines, figs)
    methods = sorted({m for r in runs for m in (*r.calibrations, *r.refused)})
    if methods:
        lines += ["## Calibration: F RMSE against truth [nT]", ""]
        lines += _table(
            ["run"] + methods, [[r.name] + [_cal_cell(r, m, SUMMARY_KEY) for m in methods] for r in runs]
        )
        refusals = [[r.name, m, reason] for r in runs for m, reason in r.refused.items()]
        if refusals:
            lines += ["**Methods that refused a log** (the data cannot support them)", ""]
            lines += _table(["run", "method", "reason"], refusals)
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
        ["run", "duration [s]", "samples", "track length [m]", "heading RMSE [deg]", "cross-track RMSE [m]",
         "nav position RMSE [m]", "energy [Wh]"],
        rows,
    )  # fmt: skip
    proc = _processing_rows(runs)
    if proc:
        lines += ["## Diurnal correction and anomaly", ""]
        lines += [
            "The base station's variation removed from F (dF = F_base(t) - level; docs/processing.md) and "
            "the anomaly F - F_core of the core model at each sample.",
            "",
        ]
        lines += _table(
            ["run", "method", "correction", "base level F [nT]", "level", "dF range [nT]", "dF RMS [nT]",
             "core model", "anomaly mean [nT]", "anomaly range [nT]"],
            proc,
        )  # fmt: skip
    if qc_reports:
        _qc_section(qc_reports, lines)
    if map_rows:
        lines += ["## Maps", ""]
        rows = [
            [mp.name, met.get("method", "-"), met.get("n_samples", "-"), _truth_F(met).get("rmse_nT", "-"),
             _truth_F(met).get(RANK_KEY, "-"), _truth_F(met).get("bias_nT", "-"),
             _truth_F(met).get("mae_nT", "-"), _coverage(met, "68"), _coverage(met, "95")]
            for mp, met in map_rows
        ]  # fmt: skip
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
        for k, (mp, _met) in enumerate(map_rows):
            shown = ("map.png",) if k == 0 else ()  # the best map's figure is in the summary
            for fname, caption in MAP_FIGURES:
                if fname not in shown:
                    _figure(lines, figs, mp / "figures" / fname, f"{mp.name}: {caption}", base)
            f = (anomaly_figures or {}).get(mp.name)
            if f is not None and k > 0:
                caption = "Total-field anomaly: F minus the core model (after the diurnal correction)"
                _figure(lines, figs, Path(f), f"{mp.name}: {caption}", base)
    if runs:
        lines += ["## Details", ""]
        for r in runs:
            _run_details(r, base, lines, figs)
        if methods:
            lines += ["<details>", "<summary>Every calibration metric against truth</summary>", ""]
            for key in ERROR_KEYS:
                rows = [[r.name] + [_cal_cell(r, m, key) for m in methods] for r in runs]
                if any(c not in ("-", "refused") for row in rows for c in row[1:]):
                    lines += [f"**{key}**", ""] + _table(["run"] + methods, rows)
            lines += ["</details>", ""]
    return "\n".join(lines) + "\n", figs
