"""The report opens with its summary, links figures relatively and folds per-track details."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from asvsim.cli import main
from asvsim.report import collect, collect_maps, markdown

PNG = b"\x89PNG\r\n\x1a\n fake"


def _tree(root: Path) -> tuple[list[Path], list[Path]]:
    """Two runs (affine better on one, ellipsoid on the other; 3d refused on one) and two maps."""
    runs = []
    scored = (("t1", {"affine": 5.0, "ellipsoid": 9.0}), ("t2", {"affine": 7.0, "ellipsoid": 6.5}))
    for name, scores in scored:
        r = root / "runs" / name
        (r / "figures").mkdir(parents=True)
        (r / "figures" / "trajectory.png").write_bytes(PNG)
        (r / "metrics.json").write_text(json.dumps({"duration_s": 100.0, "distance_m": 50.0}))
        for m, v in scores.items():
            c = r / "calibration" / m
            c.mkdir(parents=True)
            (c / "calibration.json").write_text(json.dumps({"method": m}))
            (c / "metrics.json").write_text(json.dumps({"F_rmse_nT": v, "D_rmse_deg": 0.1}))
        runs.append(r)
    refused = runs[0] / "calibration" / "3d"
    refused.mkdir()
    (refused / "refused.json").write_text(json.dumps({"reason": "heading coverage 200 deg"}))
    maps = []
    for name, rmse in (("lin", 12.0), ("gp", 8.0)):
        mp = root / "map" / name
        (mp / "figures").mkdir(parents=True)
        (mp / "figures" / "map.png").write_bytes(PNG)
        met = {"method": name, "n_samples": 10, "truth": {"F_nT": {"rmse_nT": rmse, "coverage_95": 0.95}}}
        (mp / "map_metrics.json").write_text(json.dumps(met))
        maps.append(mp)
    return runs, maps


def test_summary_first_best_per_track_and_best_map(tmp_path):
    runs, maps = _tree(tmp_path)
    md, figs = markdown(collect(runs), collect_maps(maps), base_dir=tmp_path / "report")
    assert md.index("## Summary") < md.index("## Calibration") < md.index("## Runs") < md.index("## Details")
    summary = md.split("## Summary", 1)[1].split("\n## ", 1)[0]
    assert "**gp**" in summary and "8 nT" in summary and "lin 12 nT" in summary
    assert "| t1 | affine | 5 |" in summary and "| t2 | ellipsoid | 6.5 |" in summary
    assert "map/gp/figures/map.png" in summary  # the best map's figure, not the first map's
    # one compact table, method x track, with the refusal marked
    assert "| run | 3d | affine | ellipsoid |" in md and "| t1 | refused | 5 | 9 |" in md
    # every figure link is relative, and each track's details sit in a folding block
    links = [line.split("](", 1)[1].rstrip(")") for line in md.splitlines() if line.startswith("![")]
    assert links and all(not Path(link).is_absolute() for link in links)
    assert md.count("<details>") == len(runs) + 1 and md.count("</details>") == md.count("<details>")


def test_report_folder_moves_with_its_inputs(tmp_path):
    runs, maps = _tree(tmp_path / "survey")
    args = ["report", *map(str, runs), *sum((["--map", str(m)] for m in maps), []), "--out"]
    assert main([*args, str(tmp_path / "survey" / "report")]) == 0
    moved = tmp_path / "elsewhere"
    shutil.move(tmp_path / "survey", moved)
    md = (moved / "report" / "report.md").read_text()
    links = [line.split("](", 1)[1].rstrip(")") for line in md.splitlines() if line.startswith("![")]
    assert links and all((moved / "report" / link).is_file() for link in links)
    page = (moved / "report" / "report.html").read_text()
    assert page.count("<img") == len(links) and "<details>" in page and "<strong>gp</strong>" in page
    assert page.index("Summary") < page.index("Runs")


def test_quality_control_section_from_a_qc_folder(tmp_path, capsys):
    runs, maps = _tree(tmp_path)
    q = tmp_path / "qc"
    q.mkdir()
    heading = {"peak_to_peak_nT": 14.8, "table": [{"heading_deg": 0, "error_nT": 3.0, "lines": 2}]}
    crossovers = {
        "count": 121, "rms_before_nT": 10.6, "rms_after_nT": 1.17, "noise_floor_nT": 0.8, "level": "heading",
    }  # fmt: skip
    rep = {
        "noise_nT": 0.7, "normalised_d4_nT": 0.36, "spikes": {"count": 2},
        "lines": [{"noise_flag": True}, {}], "crossovers": crossovers, "heading_error": heading,
        "minimum_detectable_anomaly_nT": 3.2,
    }  # fmt: skip
    (q / "qc.json").write_text(json.dumps(rep))
    out = tmp_path / "r"
    assert main(["report", *map(str, runs), "--qc", str(q), "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "| qc | 0.7 | 0.36 | 2 | 2 (1 flagged) | 121 | 10.6 | 1.17 | 0.8 | heading | - | 3.2 |" in md
    assert "**qc: heading error** (peak to peak 14.8 nT)" in md and "| 0 | 3 | 2 |" in md
    capsys.readouterr()
    assert (
        main(["report", *map(str, runs), "--qc", str(tmp_path / "runs"), "--out", str(tmp_path / "r2")]) == 2
    )
    assert "no qc.json" in capsys.readouterr().err and not (tmp_path / "r2").exists()


def test_maps_are_ranked_by_the_error_with_the_common_level_removed(tmp_path):
    """The survey's common level is unobservable and shared by every map: the summary ranks by
    the RMSE without it (a map with the smaller plain RMSE but the worse shape comes second)."""
    runs, maps = _tree(tmp_path)
    for mp, plain, shape in ((maps[0], 9.0, 6.0), (maps[1], 10.0, 4.0)):
        met = {"method": mp.name, "truth": {"F_nT": {"rmse_nT": plain, "rmse_offset_removed_nT": shape}}}
        (mp / "map_metrics.json").write_text(json.dumps(met))
    md, _ = markdown(collect(runs), collect_maps(maps))
    summary = md.split("## Summary", 1)[1].split("\n## ", 1)[0]
    assert f"**{maps[1].name}**" in summary and "**4 nT** with the survey's common level removed" in summary
    assert f"{maps[0].name} 6 nT (9)" in summary
