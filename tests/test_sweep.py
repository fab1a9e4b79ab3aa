"""Parameter sweeps: validation before any run, executor independence, failures, resume, Dask."""

import csv
import math
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asvsim import sweep as sw
from asvsim.cli import main
from asvsim.mission.runner import run_mission
from asvsim.mission.scenario import Scenario
from asvsim.mission.toml_io import dumps

ROOT = Path(__file__).resolve().parents[1]
SHORT_S = 120.0  # missions cut short: the sweep machinery, not the survey, is under test
UNSTABLE_CG_M = 1.5  # kriso: GM_T = 0.91 m - cg height; 1.5 m capsizes the hydrostatics


@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory) -> Path:
    """field_disturbed cut to SHORT_S seconds, written beside an absolute plan path, no [world]."""
    base = Scenario.load(ROOT / "scenarios" / "field_disturbed.toml")
    raw = {k: v for k, v in base.raw.items() if k != "world"}
    raw["scenario"] = {**raw["scenario"], "max_duration_s": SHORT_S, "name": "short"}
    raw["mission"] = {**raw["mission"], "plan": str((ROOT / "missions" / "jangseong_5.csv").resolve())}
    path = tmp_path_factory.mktemp("scen") / "short.toml"
    path.write_text(dumps(raw))
    return path


def read(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(
    "text,value",
    [
        ("3", 3),
        ("2.5", 2.5),
        ("-1e3", -1000.0),
        ("true", True),
        ('"ilos"', "ilos"),
        ("ilos", "ilos"),
        ("'a,b'", "a,b"),
    ],
)
def test_values_parse_as_toml_scalars(text, value):
    assert sw.parse_value(text) == value and type(sw.parse_value(text)) is type(value)


def test_param_splits_on_commas_outside_quotes():
    assert sw.parse_param('guidance.law="los",ilos') == ("guidance.law", ["los", "ilos"])
    assert sw.parse_param("control.heading_kp=1,2.5") == ("control.heading_kp", [1, 2.5])
    with pytest.raises(sw.SweepError):
        sw.parse_param("control.heading_kp")
    with pytest.raises(sw.SweepError):
        sw.parse_param("control.heading_kp=1,,2")


@settings(max_examples=40, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_float_values_round_trip_through_their_csv_text(x):
    assert sw.format_value(sw.parse_value(sw.format_value(x))) == sw.format_value(x)
    assert float(sw.format_value(x)) == x


def test_plan_is_cartesian_grid_times_seeds(short_scenario):
    s = Scenario.load(short_scenario)
    plan = sw.plan_sweep(s, [("control.heading_kp", [200, 300.0, 450]), ("guidance.law", ["los", "ilos"])], 3)
    assert len(plan.points) == 6 and len(plan.runs) == 18
    assert [r.seed for r in plan.runs[:4]] == [s.seed, s.seed + 1, s.seed + 2, s.seed]
    swept = sw.plan_sweep(s, [("scenario.seed", [10, 20])], 2)  # sweeping the seed itself works
    assert [r.seed for r in swept.runs] == [10, 11, 20, 21]
    assert plan.labels[0] == ("200.0", "los")  # canonical validated values
    assert plan.points[5].cfg["control"]["heading_kp"] == 450.0
    assert plan.points[5].cfg["guidance"]["law"] == "ilos"


@pytest.mark.parametrize(
    "param,needle",
    [
        ("control.heading_kpp=1,2", "unknown key [control] heading_kpp"),
        ("control.heading_kp=300,-5", "heading_kp = -5"),
        ("guidance.law=los,zigzag", "guidance] law = 'zigzag'"),
        ("nosuch.key=1", "unknown table [nosuch]"),
        ("world.date=2020-01-01", "does not change the tracking runs"),
        ("sensors.gnss.rate_hz=5,10", "sensors.gnss.rate_hz: unknown key"),
        ("navigation.gnss_std_m=-1", "navigation.gnss_std_m"),
    ],
)
def test_bad_key_or_value_stops_before_any_run(short_scenario, tmp_path, capsys, param, needle):
    out = tmp_path / "out"
    code = main(["sweep", str(short_scenario), "--param", param, "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert needle in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_rows_equal_single_runs_and_failures_are_recorded(short_scenario, tmp_path):
    """Local processes, several missions per task; a capsizing centre of gravity fails inside
    its task (the schema allows it, derive_coefficients rejects it) and the rest finish."""
    s = Scenario.load(short_scenario)
    plan = sw.plan_sweep(
        s,
        [
            ("control.heading_kp", [250.0, 500.0]),
            ("vessel.cg_height_above_waterline_m", [0.25, UNSTABLE_CG_M]),
        ],
        2,
    )
    res = sw.run_sweep(plan, tmp_path / "a", "local", workers=2, runs_per_task=3, progress=False)
    rows = read(tmp_path / "a" / "sweep.csv")
    assert len(rows) == 8 and res.failed == 4
    assert rows == res.rows
    for row in rows:
        if float(row["vessel.cg_height_above_waterline_m"]) == UNSTABLE_CG_M:
            assert "unstable hydrostatics" in row["error"] and math.isnan(float(row["cross_track_rmse_m"]))
            continue
        assert row["error"] == "" and row["navigation"] == "perfect"
        single = s.with_overrides({"control.heading_kp": float(row["control.heading_kp"])})
        m = run_mission(single, int(row["seed"])).metrics  # what `asvsim run` reports
        for k in sw.metric_names():
            v = m.get(k, float("nan"))
            if isinstance(v, float) and not math.isnan(v):
                assert float(row[k]) == pytest.approx(v, rel=1e-13, abs=1e-300), k
            else:
                assert row[k] == str(v), k
    assert (tmp_path / "a" / "figures" / "sweep_summary.png").stat().st_size > 0


def test_sensor_equipped_scenarios_sweep_with_the_ekf_like_asvsim_run(tmp_path):
    """With [world] (sensors) the tracking runs on the EKF estimate, as `asvsim run` does; the
    row equals run_mission's metrics, and --navigation perfect reproduces the true-state loop."""
    base = Scenario.load(ROOT / "scenarios" / "field_disturbed.toml").with_overrides(
        {"scenario.max_duration_s": 60.0}
    )
    plan = sw.plan_sweep(base, [("control.heading_kd", [400.0])], 1)
    res = sw.run_sweep(plan, tmp_path / "ekf", "local", workers=1, progress=False, figures=False)
    row = res.rows[0]
    m = run_mission(base.with_overrides({"control.heading_kd": 400.0})).metrics
    assert m["navigation"] == row["navigation"] == "ekf"
    for k in ("cross_track_rmse_m", "heading_rmse_deg", "energy_Wh", "nav_position_rmse_m"):
        assert float(row[k]) == pytest.approx(m[k], rel=1e-13), k
    perfect = sw.run_sweep(plan, tmp_path / "p", "local", workers=1, progress=False, figures=False,
                           navigation="perfect").rows[0]  # fmt: skip
    assert perfect["navigation"] == "perfect" and perfect["cross_track_rmse_m"] != row["cross_track_rmse_m"]
    with pytest.raises(sw.SweepError, match="navigation"):  # resume must not mix the two loops
        sw.run_sweep(plan, tmp_path / "p", "local", workers=1, progress=False, figures=False)


def test_results_do_not_depend_on_executor_or_workers(short_scenario, tmp_path):
    pytest.importorskip("distributed")
    s = Scenario.load(short_scenario)
    plan = sw.plan_sweep(
        s, [("guidance.cross_track_gain_per_m", [0.1, 0.4]), ("guidance.law", ["blended", "ilos"])], 2
    )
    a = sw.run_sweep(
        plan, tmp_path / "local", "local", workers=1, runs_per_task=8, progress=False, figures=False
    )
    b = sw.run_sweep(
        plan, tmp_path / "dask", "dask", workers=2, runs_per_task=1, progress=False, figures=False
    )
    assert a.failed == 0 and len(a.rows) == 8
    assert a.rows == b.rows
    assert (tmp_path / "local" / "sweep.csv").read_bytes() == (tmp_path / "dask" / "sweep.csv").read_bytes()


def test_resume_skips_finished_rows_and_retries_failed(short_scenario, tmp_path):
    s = Scenario.load(short_scenario)
    out = tmp_path / "out"
    first = sw.plan_sweep(s, [("vessel.cg_height_above_waterline_m", [0.25, UNSTABLE_CG_M])], 2)
    r1 = sw.run_sweep(first, out, "local", workers=1, progress=False, figures=False)
    assert (r1.ran, r1.failed) == (4, 2)
    # tamper with a finished row: a resumed sweep must keep it rather than recompute it
    rows = read(out / "sweep.csv")
    rows[0]["cross_track_rmse_m"] = "123.0"
    sw.write_rows(out / "sweep.csv", first.columns, rows)
    bigger = sw.plan_sweep(s, [("vessel.cg_height_above_waterline_m", [0.25, UNSTABLE_CG_M, 0.3])], 2)
    r2 = sw.run_sweep(bigger, out, "local", workers=1, progress=False, figures=False)
    assert r2.skipped == 2 and r2.ran == 4  # 2 failed retried + 2 new
    rows2 = read(out / "sweep.csv")
    assert len(rows2) == 6 and rows2[0]["cross_track_rmse_m"] == "123.0"
    assert [r["vessel.cg_height_above_waterline_m"] for r in rows2] == ["0.25"] * 2 + ["1.5"] * 2 + [
        "0.3"
    ] * 2
    # a different sweep (keys) into the same folder is refused
    other = sw.plan_sweep(s, [("control.heading_kp", [300.0])], 1)
    with pytest.raises(sw.SweepError, match="differ"):
        sw.run_sweep(other, out, "local", workers=1, progress=False, figures=False)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_unreachable_scheduler_is_a_one_line_error(short_scenario, tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setattr(sw.executors, "SCHEDULER_TIMEOUT_S", 2.0)
    out = tmp_path / "out"
    code = main(
        [
            "sweep",
            str(short_scenario),
            "--param",
            "control.heading_kp=300",
            "--out",
            str(out),
            "--scheduler",
            f"tcp://127.0.0.1:{_free_port()}",
            "--quiet",
        ]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2 and "cannot reach the Dask scheduler" in err and len(err.splitlines()) == 1
    assert not (out / "sweep.csv").exists()


def test_sweep_through_separate_dask_scheduler_and_worker(short_scenario, tmp_path, capsys):
    pytest.importorskip("distributed")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                [*dask, "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                env=env,
                cwd=ROOT,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "distributed.cli.dask_worker",
                    addr,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--no-dashboard",
                ],
                env=env,
                cwd=ROOT,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(addr, timeout=5) as client:
                    client.wait_for_workers(1, timeout=60)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.5)
        out = tmp_path / "cluster"
        args = [
            "sweep",
            str(short_scenario),
            "--param",
            "control.heading_kd=300,600",
            "--seeds",
            "2",
            "--out",
        ]
        assert main([*args, str(out), "--scheduler", addr, "--quiet"]) == 0
        assert main([*args, str(tmp_path / "local"), "--workers", "1", "--quiet"]) == 0
        assert read(out / "sweep.csv") == read(tmp_path / "local" / "sweep.csv")
        assert len(read(out / "sweep.csv")) == 4
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_tasks_respect_the_record_memory_budget(short_scenario):
    """run_batch keeps max_duration x record rate rows of 22 float64 columns per mission; a
    two-day limit (300 MB per mission) puts every mission in its own task."""
    s = Scenario.load(short_scenario)
    rows = SHORT_S * 10.0 + 2
    assert sw.batch_limit(s, 10**8) == int(10**8 // (rows * 22 * 8))
    long = s.with_overrides({"scenario.max_duration_s": 172800.0})
    plan = sw.plan_sweep(long, [("control.heading_kp", [200.0, 300.0, 400.0])], 2)
    assert [len(t) for t in sw.group_runs(plan, plan.runs, 16)] == [1] * 6
    plan = sw.plan_sweep(s, [("control.heading_kp", [200.0, 300.0, 400.0])], 2)
    assert [len(t) for t in sw.group_runs(plan, plan.runs, 4)] == [4, 2]


def test_cli_help_names_every_executor_and_navigation_mode():
    from asvsim.commands import sweep as cmd

    assert all(name in cmd.EXECUTOR_HELP for name in sw.EXECUTORS)
    assert all(name in cmd.NAVIGATION_HELP for name in sw.NAVIGATION_MODES)
