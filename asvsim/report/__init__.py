"""The survey report: what the runs, calibrations and maps found, as Markdown and HTML.

:func:`collect` reads run folders as ``asvsim run`` writes them, each optionally with
``calibration/<method>/`` sub-folders as ``asvsim calibrate`` writes them, plus map folders as
``asvsim map`` writes them (:func:`collect_maps`). :func:`write_report` renders ``report.md``
(figures linked relative to the report's folder) and ``report.html`` (figures embedded as
base64 PNG, one self-contained file), and draws each map's total-field anomaly (``anomaly_nT``
of map.nc: F minus the core model) into ``figures/``. The report opens with its summary
(:mod:`asvsim.report._markdown` gives the order).
"""

from __future__ import annotations

import os
from pathlib import Path

from asvsim.io import atomic_open
from asvsim.report._collect import RunEntry, collect, collect_maps, collect_qc, read_json
from asvsim.report._html import render_html
from asvsim.report._markdown import markdown

__all__ = ["RunEntry", "anomaly_figures", "collect", "collect_maps", "collect_qc", "markdown", "read_json",
           "render_html", "write_report"]  # fmt: skip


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


def write_report(
    run_dirs: list, map_dirs: list, out_dir: str | os.PathLike, qc_dirs: list | None = None
) -> list[Path]:
    """Write ``report.md`` and ``report.html`` (and the maps' anomaly figures under
    ``figures/``) into ``out_dir``; returns the paths of the report files. ``qc_dirs``: folders
    written by ``asvsim qc`` (their qc.json make the quality-control section)."""
    runs = collect(run_dirs)
    maps = collect_maps(map_dirs)
    qc_reports = collect_qc(qc_dirs or [])
    out = Path(out_dir)
    anomaly = anomaly_figures(maps, out / "figures")
    md, _ = markdown(runs, maps, anomaly_figures=anomaly, base_dir=out, qc_reports=qc_reports)
    with atomic_open(out / "report.md") as f:
        f.write(md)
    with atomic_open(out / "report.html") as f:
        f.write(render_html(md, out))
    return [out / "report.md", out / "report.html"]
