"""Crossovers, least-squares levelling and decorrugation (asvsim.processing), and the map's
--level option."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from processing_survey import survey

from asvsim.errors import LevellingError
from asvsim.processing.crossovers import find_crossovers
from asvsim.processing.decorrugation import decorrugate
from asvsim.processing.leveling import LEVELS, MODELS, level, level_survey
from asvsim.processing.lines import segment_lines

SPACING, LENGTH = 20.0, 120.0
TIES = (10.0, 60.0, 110.0)


def _one(noise_m=0.0, rng=None, shift=(0.0, 0.0), n_lines=6, ties=TIES, step_m=0.2):
    xy, t, h, line, tie = survey(n_lines, SPACING, LENGTH, ties, step_m=step_m, noise_m=noise_m, rng=rng)
    return xy + np.asarray(shift), t, h, line, tie


def _field(xy):
    """A smooth anomaly (nT): a bump and a gradient."""
    return 30.0 * np.exp(-((xy[:, 0] - 50) ** 2 + (xy[:, 1] - 60) ** 2) / 800.0) + 0.1 * xy[:, 0]


def _merged(n_files=3, noise_m=0.2, seed=1):
    rng = np.random.default_rng(seed)
    parts = [_one(noise_m, rng, (7.0 * k, 3.0 * k)) for k in range(n_files)]
    xy = np.vstack([p[0] for p in parts])
    t = np.concatenate([p[1] for p in parts])
    h = np.concatenate([p[2] for p in parts])
    f = np.concatenate([np.full(len(p[0]), k) for k, p in enumerate(parts)])
    return xy, t, h, f, rng


def test_crossings_of_a_grid_of_lines_and_ties_are_exact():
    xy, t, _h, line, tie = _one()
    c = segment_lines(xy, time_s=t)
    x = find_crossovers(xy, c["line_id"])
    assert x.count == 6 * len(TIES)
    # every crossing is at (k * spacing, tie northing), within a few centimetres
    ex = np.round(x.x_m / SPACING) * SPACING
    ey = np.array([min(TIES, key=lambda y: abs(y - v)) for v in x.y_m])
    assert np.max(np.hypot(x.x_m - ex, x.y_m - ey)) < 0.05
    assert np.all(x.angle_deg > 85.0)
    # a linear field interpolates exactly: both sides agree, and equal the field there
    a, b = x.values_at(_field(xy) * 0 + 2.0 * xy[:, 0] - 3.0 * xy[:, 1])
    assert np.allclose(a, b, atol=1e-6)
    assert np.allclose(a, 2.0 * x.x_m - 3.0 * x.y_m, atol=0.2)
    # line a holds the earlier sample
    assert np.all(x.index_a < x.index_b)


def test_crossover_differences_are_the_line_offsets():
    xy, t, _h, line, tie = _one(noise_m=0.2, rng=np.random.default_rng(3))
    c = segment_lines(xy, time_s=t)
    lid = c["line_id"]
    off = np.arange(lid.max() + 1) * 1.5 - 4.0
    v = _field(xy) + np.where(lid >= 0, off[np.maximum(lid, 0)], 0.0)
    x = find_crossovers(xy, lid)
    d = x.differences(v) - x.differences(_field(xy))
    assert np.allclose(d, off[x.line_a] - off[x.line_b], atol=1e-9)


def test_noise_only_crossover_rms_matches_the_floor():
    """White noise alone: the crossover RMS is the interpolation floor sigma sqrt(mean g)."""
    rng = np.random.default_rng(4)
    xy, t, _h, _line, _tie = survey(20, 10.0, 200.0, tuple(np.arange(5.0, 200.0, 10.0)), step_m=0.5)
    c = segment_lines(xy, time_s=t)
    x = find_crossovers(xy, c["line_id"])
    assert x.count == 20 * 20
    sigma = 0.7
    rms = [x.rms_nT(_field(xy) + rng.normal(0, sigma, len(xy))) for _ in range(5)]
    floor = x.noise_floor_nT(sigma)
    assert sigma * np.sqrt(4 / 3) * 0.9 < floor < sigma * np.sqrt(2) + 1e-9
    assert abs(np.mean(rms) / floor - 1.0) < 0.08


def _heading_error(h_deg, coef):
    h = np.deg2rad(h_deg)
    return coef @ np.vstack([np.ones_like(h), np.cos(h), np.sin(h), np.cos(2 * h), np.sin(2 * h)])


def test_heading_levelling_recovers_injected_per_file_heading_errors():
    xy, t, h, f, rng = _merged()
    coef = np.array([[3.0, 2.0, -1.0, 1.5, 0.0], [-2.0, 0.0, 1.0, -1.0, 0.0], [1.0, -1.0, 0.5, 0.0, 0.0]])
    err = np.zeros(len(xy))
    for k in range(3):
        err[f == k] = _heading_error(h[f == k], coef[k])
    sigma = 0.5
    v = _field(xy) + err + rng.normal(0, sigma, len(xy))
    r = level_survey(xy, v, f, "heading", time_s=t, heading_deg=h)
    got = r.levelling.coefficient_array()
    truth = coef.copy()
    truth[:, 0] -= truth[:, 0].mean()  # the gauge: zero mean of the file constants
    # the lines run at 0/180 and the ties at 90/270: sin 2H is zero on all of them, unobservable
    assert np.allclose(got[:, :4], truth[:, :4], atol=0.3)
    assert np.allclose(got[:, 4], 0.0, atol=0.05)
    assert abs(got[:, 0].sum()) < 1e-6
    # the crossover RMS falls from several nT to the noise floor
    before, after = r.steps[0]["rms_nT"], r.steps[1]["rms_nT"]
    floor = r.crossovers.noise_floor_nT(sigma)
    assert before > 5 * floor
    assert after < 1.2 * floor
    # the levelled values match the truth up to the common level
    res = r.F_levelled_nT - _field(xy)
    assert np.std(res) < 1.5 * sigma


@pytest.mark.parametrize("model", ["files", "lines", "drift"])
def test_constant_line_and_drift_models_recover_their_injected_errors(model):
    xy, t, h, f, rng = _merged(noise_m=0.0)
    lines = segment_lines(xy, group=f, time_s=t)
    lid = lines["line_id"]
    if model == "files":
        truth = np.array([4.0, -1.0, 0.0])[f]
    elif model == "lines":
        off = rng.normal(0, 3.0, lid.max() + 1)
        truth = np.array([4.0, -1.0, 0.0])[f] + np.where(lid >= 0, off[np.maximum(lid, 0)], 0.0)
    else:
        slope = np.array([2.0, -3.0, 1.0])
        tau = np.zeros(len(t))
        for k in range(3):
            m = f == k
            tau[m] = (t[m] - t[m].mean()) / (0.5 * np.ptp(t[m]))
        truth = np.array([4.0, -1.0, 0.0])[f] + slope[f] * tau
    v = _field(xy) + truth
    r = level_survey(xy, v, f, model, time_s=t, lines=lines)
    on = lid >= 0
    res = (r.F_levelled_nT - _field(xy))[on]
    # recovered up to the common level (a per-line model: on the lines that crossovers reach)
    chk = r.checked[on]
    assert np.std(res[chk]) < 0.05 * np.std(truth[on]) + 0.05
    assert r.steps[-1]["rms_nT"] < 0.05 * r.steps[0]["rms_nT"]


def test_gauge_and_regularisation_keep_a_barely_crossed_file_well_posed():
    """A fourth file crossing the others once: finite coefficients, zero-mean constants."""
    xy, t, h, f, rng = _merged()
    extra, te, he, _l, _t = survey(1, SPACING, 40.0, (), step_m=0.2)
    extra = extra[:, ::-1] + [-5.0, 30.0]  # one east-west line through the lines of file 0
    he = np.full(len(extra), 90.0)
    xy = np.vstack([xy, extra])
    t = np.concatenate([t, te])
    h = np.concatenate([h, he])
    f = np.concatenate([f, np.full(len(extra), 3)])
    v = _field(xy) + rng.normal(0, 0.5, len(xy))
    r = level_survey(xy, v, f, "heading", time_s=t, heading_deg=h)
    got = r.levelling.coefficient_array()
    assert np.all(np.isfinite(got))
    assert abs(got[:, 0].sum()) < 1e-6
    # with no error injected, the corrections stay small
    assert np.max(np.abs(r.correction_nT)) < 2.0


def test_outlier_crossovers_are_dropped():
    xy, t, h, f, rng = _merged()
    v = _field(xy) + np.array([2.0, -1.0, -1.0])[f] + rng.normal(0, 0.3, len(xy))
    lines = segment_lines(xy, group=f, time_s=t)
    x = find_crossovers(xy, lines["line_id"])
    spiked = v.copy()
    for i in np.floor(x.index_a[:3]).astype(int):  # spikes of 200 nT right at three crossings
        spiked[i : i + 2] += 200.0
    clean = level(v, x, "files", f)
    robust = level(spiked, x, "files", f)
    assert (~robust.crossovers_used).sum() >= 3
    assert np.allclose(robust.coefficient_array(), clean.coefficient_array(), atol=0.1)


def test_heading_current_model_recovers_current_coefficients():
    xy, t, h, f, rng = _merged()
    cur = np.column_stack([5 + 2 * np.sin(t / 37.0 + f), 5 + 2 * np.cos(t / 53.0 - f)])
    k_true = np.array([[0.8, -0.5], [0.0, 0.4], [-0.3, 0.2]])
    err = np.sum(cur * k_true[f], axis=1)
    v = _field(xy) + err + rng.normal(0, 0.3, len(xy))
    r = level_survey(xy, v, f, "heading-current", time_s=t, heading_deg=h, currents_A=cur)
    got = r.levelling.coefficient_array()[:, 5:]
    assert np.allclose(got, k_true, atol=0.15)
    assert r.steps[1]["rms_nT"] < 0.3 * r.steps[0]["rms_nT"]


def test_bad_requests_raise_one_line_errors():
    xy, t, h, f, _rng = _merged(n_files=1)
    v = _field(xy)
    lines = segment_lines(xy, time_s=t)
    x = find_crossovers(xy, lines["line_id"])
    with pytest.raises(LevellingError, match="unknown"):
        level(v, x, "bogus", f)
    with pytest.raises(LevellingError, match="heading"):
        level(v, x, "heading", f)
    with pytest.raises(LevellingError, match="time_s"):
        level(v, x, "drift", f)
    with pytest.raises(LevellingError, match="one value per sample"):
        level(v, x, "files", f[:-1])
    assert set(MODELS) < set(LEVELS) and "none" in LEVELS


def test_decorrugation_removes_alternating_stripes_and_leaves_a_smooth_field():
    rng = np.random.default_rng(5)
    xy, t, _h, _line, _tie = survey(12, 20.0, 240.0, (10.0, 120.0, 230.0), step_m=0.4, noise_m=0.1, rng=rng)
    lines = segment_lines(xy, time_s=t)
    lid, tie = lines["line_id"], lines["is_tie"]
    survey_line = (lid >= 0) & (tie == 0)
    stripes = np.where(survey_line, 2.0 * (-1.0) ** np.maximum(lid, 0), 0.0)
    smooth = 30 * np.exp(-((xy[:, 0] - 110) ** 2 + (xy[:, 1] - 120) ** 2) / 5000.0)
    d = decorrugate(xy, smooth + stripes, lines)
    assert abs(d.line_spacing_m - 20.0) < 0.5
    inner = survey_line & (xy[:, 0] > 30) & (xy[:, 0] < 190) & (xy[:, 1] > 40) & (xy[:, 1] < 200)
    left = (smooth + stripes - d.correction_nT - smooth)[inner]
    assert np.sqrt(np.mean((left - left.mean()) ** 2)) < 0.35 * 2.0
    # without stripes the correction is small against the field
    d0 = decorrugate(xy, smooth, lines)
    assert np.sqrt(np.mean(d0.correction_nT[inner] ** 2)) < 0.05 * np.std(smooth[inner])
    # and the step reports the crossover RMS before and after it
    r = level_survey(xy, smooth + stripes, np.zeros(len(xy)), "none", time_s=t, lines=lines, decorrugate=True)
    assert [s["step"] for s in r.steps] == ["input", "decorrugation"]
    assert r.steps[1]["rms_nT"] < r.steps[0]["rms_nT"]


def _write_csvs(tmp_path, offsets=(3.0, -3.0)):
    """Two files of the synthetic survey as calibrated CSVs (lat/lon from a UTM zone 52 offset)."""
    from asvsim.data import write_table
    from asvsim.geo import UTMProjection

    utm = UTMProjection(52, True)
    paths = []
    rng = np.random.default_rng(7)
    for k, o in enumerate(offsets):
        xy, t, h, _l, _t = _one(0.1, rng, (7.0 * k, 3.0 * k), step_m=1.0)
        lat, lon = utm.inverse(xy[:, 0] + 302000.0, xy[:, 1] + 3914900.0)
        F = 50000.0 + _field(xy) + o + rng.normal(0, 0.3, len(xy))
        cols = {"time_s": t, "lat_deg": lat, "lon_deg": lon, "yaw_deg": h, "F_nT": F,
                "D_deg": np.full(len(t), -8.0), "I_deg": np.full(len(t), 52.0),
                "F_ref_nT": np.full(len(t), 50000.0)}  # fmt: skip
        p = tmp_path / f"cal{k}.csv"
        write_table(p, cols)
        paths.append(str(p))
    return paths


def test_map_level_files_writes_levelling_json(tmp_path, capsys):
    from asvsim.cli import main

    paths = _write_csvs(tmp_path)
    out = tmp_path / "map"
    cmd = ["map", *paths, "--out", str(out), "--method", "linear", "--level", "files", "--no-cv"]
    assert main(cmd) == 0
    assert "RMS after each step: input" in capsys.readouterr().out
    lev = json.loads((out / "levelling.json").read_text())
    assert lev["model"] == "files"
    steps = {s["step"]: s["rms_nT"] for s in lev["steps"]}
    assert steps["input"] > 4.0 and steps["files"] < 0.8
    c = {r["file"]: r["constant_nT"] for r in lev["levelling"]["coefficients"][0]["values"]}
    assert abs((c[0] - c[1]) - 6.0) < 0.2
    m = json.loads((out / "map_metrics.json").read_text())
    assert m["crossover_rms_nT"] == steps
    bad = subprocess.run(
        [sys.executable, "-m", "asvsim", *cmd[:-3], "--level", "bogus"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "--level" in bad.stderr


def test_cli_level_choices_agree_with_the_library():
    from asvsim.commands import map as map_cmd
    from asvsim.commands import qc as qc_cmd
    from asvsim.mapping.workflow import DEFAULT_LEVEL
    from asvsim.processing.leveling import CHOICES

    assert tuple(map_cmd.LEVEL_CHOICES) == CHOICES == tuple(qc_cmd.LEVEL_CHOICES) == ("auto", *LEVELS)
    assert map_cmd.DEFAULT_LEVEL == DEFAULT_LEVEL == qc_cmd.DEFAULT_LEVEL


def test_auto_picks_heading_current_only_with_thruster_currents():
    from asvsim.processing.leveling import choose_model

    assert choose_model("auto", True) == "heading-current"
    assert choose_model("auto", False) == "heading"
    assert choose_model("lines", True) == "lines"


def test_auto_steps_down_to_what_the_crossovers_determine():
    """2 crossovers per free coefficient (per-file coefficients x files - 1 gauge): the demo's
    121 crossovers over 5 files carry heading-current (7 x 5 - 1 = 34), fewer step down."""
    from asvsim.processing.leveling import choose_model

    assert choose_model("auto", True, n_crossovers=121, n_files=5) == "heading-current"
    assert choose_model("auto", True, n_crossovers=67, n_files=5) == "heading"  # 68 needed
    assert choose_model("auto", False, n_crossovers=48, n_files=5) == "heading"
    assert choose_model("auto", False, n_crossovers=47, n_files=5) == "files"
    assert choose_model("auto", False, n_crossovers=1, n_files=2) == "none"
    assert choose_model("heading", False, n_crossovers=1, n_files=2) == "heading"  # explicit: kept


def test_one_crossover_is_not_levelled_to_zero_by_auto():
    from asvsim.processing.leveling import level_survey

    t = np.arange(-60.0, 60.0, 1.0)
    xy = np.vstack([np.column_stack([t, np.zeros_like(t)]), np.column_stack([np.zeros_like(t), t])])
    f = np.repeat([0, 1], t.size)
    v = np.where(f == 1, 5.0, 0.0) + 0.1 * np.random.default_rng(0).standard_normal(f.size)
    rep = level_survey(xy, v, f, "auto")
    assert rep.crossovers.count == 1 and rep.model == "none" and [s["step"] for s in rep.steps] == ["input"]
    assert rep.steps[0]["rms_nT"] > 4.0 and rep.to_dict()["model"] == "none"
    forced = level_survey(xy, v, f, "files")  # an explicit model is fitted (and says so)
    assert forced.model == "files" and forced.steps[-1]["rms_nT"] < 0.5


def test_map_leaves_out_turns_and_unchecked_lines(tmp_path):
    from asvsim.mapping.workflow import make_map

    paths = _write_csvs(tmp_path)
    kept = make_map(paths, method="linear", level="files", cross_validation=False, lines_only=False)
    lines = make_map(paths, method="linear", level="files", cross_validation=False)
    s = kept.samples
    assert np.any(s["line_id"] < 0)
    assert lines.metrics["n_samples"] == int(np.sum(s["line_id"] >= 0))
    assert np.all(lines.samples["line_id"] >= 0)
    assert lines.metrics["n_left_out"]["samples"] == kept.metrics["n_samples"] - lines.metrics["n_samples"]
    # the files' injected offsets (+3, -3 nT) are the corrections, zero mean
    c = s["levelling_correction_nT"]
    f = s["file_index"]
    assert abs(np.median(c[f == 0]) - 3.0) < 0.2 and abs(np.median(c[f == 1]) + 3.0) < 0.2
