"""Bad input to every command: exit 2, one stderr line naming the problem, nothing written.

The matrix is a table of (command line, expected substring). Each case runs ``asvsim.cli.main``
in-process from an empty working folder, and the whole fixture tree (inputs, earlier outputs,
the working folder) is compared before and after: a refused command writes nothing, not even a
temporary folder. The interruption tests at the end stop commands at several points and check
that the output folder is either absent or the complete old one.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np
import pytest
from synthetic_survey import B_REF, make_survey

from asvsim.cli import main
from asvsim.data import read_table
from asvsim.io import MANIFEST_NAME

ROOT = Path(__file__).resolve().parents[1]
CALM = str(ROOT / "scenarios" / "calm_lawnmower.toml")
SCEN_DIR = str(ROOT / "scenarios")
WAYPOINT = "asvsim/WaypointTracking-v0"
REF = ",".join(f"{v:g}" for v in B_REF)


def write_csv(path: Path, columns: dict) -> None:
    names = list(columns)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(names)
        for row in zip(*(columns[n] for n in names), strict=True):
            w.writerow([repr(float(v)) for v in row])


def variant(src: Path, dst: Path, edit) -> None:
    """``dst``: the CSV ``src`` with ``edit(rows)`` applied to its rows of cells (header first)."""
    with open(src, newline="") as f:
        rows = list(csv.reader(f))
    rows = edit(rows)
    with open(dst, "w", newline="") as f:
        csv.writer(f, lineterminator="\n").writerows(rows)


def set_cell(column: str, row: int, value: str):
    """An edit setting ``column`` of data row ``row`` (file line row + 2) to ``value``."""

    def edit(rows):
        rows[row + 1][rows[0].index(column)] = value
        return rows

    return edit


def set_cells(column: str, every: int, value: str):
    def edit(rows):
        k = rows[0].index(column)
        for r in rows[1::every]:
            if r is not rows[0]:
                r[k] = value
        return rows

    return edit


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """The fixture tree: in/ (inputs), out/ (earlier outputs), work/ (the working folder)."""
    b = tmp_path_factory.mktemp("bad")
    d = b / "in"
    d.mkdir()
    (b / "work").mkdir()
    (b / "out").mkdir()
    sv = make_survey(np.random.default_rng(5), n=3000, tilt_deg=3.0)
    write_csv(d / "log.csv", dict(sv.log.columns))
    write_csv(d / "truth.csv", dict(sv.truth))
    short = make_survey(np.random.default_rng(4), n=100, tilt_deg=3.0)
    write_csv(d / "short_truth.csv", dict(short.truth))
    log = d / "log.csv"
    text = log.read_text()
    (d / "bom.csv").write_text("\ufeff" + text)
    (d / "crlf.csv").write_bytes(text.replace("\n", "\r\n").encode())
    (d / "semicolon.csv").write_text(text.replace(",", ";"))
    (d / "tab.csv").write_text(text.replace(",", "\t"))
    (d / "binary.csv").write_bytes(bytes(range(256)) * 8)
    variant(log, d / "latin1.csv", lambda rows: [rows[0] + ["note"]] + [r + ["x"] for r in rows[1:]])
    (d / "latin1.csv").write_bytes((d / "latin1.csv").read_bytes().replace(b"x\n", b"caf\xe9\n", 1))
    (d / "empty.csv").write_text("")
    (d / "header_only.csv").write_text(text.splitlines()[0] + "\n")
    variant(log, d / "no_mag_z.csv", lambda rows: [r[:-1] for r in rows])  # mag_z_nT is the last
    variant(log, d / "dup_col.csv", lambda rows: [r + [r[0]] for r in rows])
    variant(log, d / "ragged.csv", lambda rows: rows[:5] + [rows[5][:-2]] + rows[6:])

    def dup_time(rows):
        rows[6][0] = rows[5][0]
        return rows

    def jump_back(rows):
        rows[101][0] = str(float(rows[101][0]) - 50.0)
        return rows

    variant(log, d / "dup_time.csv", dup_time)
    variant(log, d / "reversed.csv", lambda rows: rows[:1] + rows[1:][::-1])
    variant(log, d / "jump_back.csv", jump_back)
    for name, col, row, value in (
        ("inf", "mag_x_nT", 8, "inf"),
        ("minus_inf", "mag_y_nT", 9, "-inf"),
        ("nan", "mag_z_nT", 10, "nan"),
        ("blank", "roll_deg", 11, ""),
        ("text", "pitch_deg", 12, "abc"),
        ("huge_mag", "mag_x_nT", 3, "1e30"),
        ("pT_mag", "mag_y_nT", 4, "300000"),
        ("lat95", "lat_deg", 5, "95"),
        ("lat_south", "lat_deg", 6, "-90.5"),
        ("lon400", "lon_deg", 7, "400"),
        ("lon_west", "lon_deg", 8, "-181"),
        ("time_inf", "time_s", 9, "inf"),
    ):
        variant(log, d / f"{name}.csv", set_cell(col, row, value))
    (d / "a_folder.csv").mkdir()
    (d / "a_folder.csv" / "x").write_text("x")
    # truth beside a corrupt truth.json
    (d / "tj").mkdir()
    write_csv(d / "tj" / "truth.csv", dict(sv.truth))
    (d / "tj" / "truth.json").write_text("{not json")
    (d / "afile").write_text("a file")
    (d / "foreign").mkdir()
    (d / "foreign" / "notes.txt").write_text("mine")
    # a calibrated log from asvsim calibrate, and variants of it
    assert main(["calibrate", str(log), "--method", "affine", "--out", str(b / "out" / "cal"),
                 "--reference-ned", REF]) == 0  # fmt: skip
    cal = b / "out" / "cal" / "calibrated.csv"
    variant(cal, d / "cal_huge_F.csv", set_cells("F_nT", 100, "1e30"))  # 1 % of rows
    variant(cal, d / "cal_inf_F.csv", set_cell("F_nT", 20, "inf"))
    variant(cal, d / "cal_lat95.csv", set_cell("lat_deg", 30, "95"))
    variant(cal, d / "cal_reversed.csv", lambda rows: rows[:1] + rows[1:][::-1])
    (d / "cal_semicolon.csv").write_text(cal.read_text().replace(",", ";"))
    (d / "cal_binary.csv").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00" * 100)
    variant(cal, d / "cal_no_lat.csv", lambda rows: [[c for k, c in enumerate(r) if rows[0][k] != "lat_deg"]
                                                     for r in rows])  # fmt: skip
    (d / "grid_garbage.nc").write_text("not netcdf at all\n")
    # report inputs
    for name, content in (("run_ok", b"{}"), ("run_badjson", b"{oops"), ("run_bin", b"\xff\xfe\x00x"),
                          ("run_list", b"[1, 2]")):  # fmt: skip
        (d / name).mkdir()
        (d / name / "metrics.json").write_bytes(content)
    (d / "run_badcal" / "calibration" / "affine").mkdir(parents=True)
    (d / "run_badcal" / "metrics.json").write_text("{}")
    (d / "run_badcal" / "calibration" / "affine" / "calibration.json").write_text('{"method": ')
    (d / "map_none").mkdir()
    (d / "map_none" / "x.txt").write_text("x")
    (d / "map_bad").mkdir()
    (d / "map_bad" / "map_metrics.json").write_text("{,}")
    # scenarios
    (d / "badkey.toml").write_text(Path(CALM).read_text() + "\n[bogus_table]\nx = 1\n")
    (d / "binary.toml").write_bytes(b"\x00\x01\x02\xff")
    (d / "latin1.toml").write_bytes(b'[scenario]\nname = "caf\xe9"\n')
    # earlier sweeps that cannot be resumed
    (d / "sweep_corrupt").mkdir()
    (d / "sweep_corrupt" / "sweep.csv").write_text("a,b\n1,2\n")
    (d / "sweep_corrupt" / "sweep.json").write_text("{")
    (d / "sweep_other").mkdir()
    (d / "sweep_other" / "sweep.csv").write_text("a,b\n1,2\n")
    (d / "sweep_other" / "sweep.json").write_text('{"scenario": "x.toml", "scenario_sha256": "00"}')
    return b


def snapshot(root: Path) -> dict:
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames + filenames:
            p = Path(dirpath) / n
            st = p.lstat()
            out[str(p.relative_to(root))] = (p.is_dir(), st.st_size, st.st_mtime_ns)
    return out


def call(argv: list[str], capsys) -> tuple[int, str]:
    capsys.readouterr()
    code = main(argv)
    return code, capsys.readouterr().err


# -- the matrix ------------------------------------------------------------------------------------
# {in}: the inputs folder, {out}: the earlier outputs, {cal}: a calibrated CSV from asvsim calibrate
CAL = ["calibrate", "{in}/log.csv", "--method", "affine", "--reference-ned", REF]
CALO = [*CAL, "--out", "{work}/o"]


def cal_log(name: str) -> list[str]:
    return ["calibrate", f"{{in}}/{name}", "--method", "affine", "--reference-ned", REF, "--out", "{work}/o"]


def field(*extra: str) -> list[str]:
    args = {"--lat": "37", "--lon": "127", "--date": "2025-01-01"}
    for k, v in zip(extra[::2], extra[1::2], strict=True):
        args[k] = v
    return ["field", *(x for kv in args.items() for x in kv)]


def map_of(name: str, *extra: str) -> list[str]:
    return ["map", name, "--out", "{work}/m", "--no-cv", *extra]


LOG_CASES = {
    "binary log": ("binary.csv", "binary data"),
    "latin-1 log": ("latin1.csv", "is not UTF-8"),
    "folder as log": ("a_folder.csv", "is a folder"),
    "missing log": ("nope.csv", "no such file"),
    "semicolon log": ("semicolon.csv", "looks semicolon-delimited; asvsim reads comma-separated CSV"),
    "tab log": ("tab.csv", "looks tab-delimited"),
    "empty log": ("empty.csv", "empty file"),
    "header only": ("header_only.csv", "no data rows"),
    "missing column": ("no_mag_z.csv", "missing column(s) mag_z_nT"),
    "duplicate column": ("dup_col.csv", "duplicate column"),
    "ragged row": ("ragged.csv", "row 6 has"),
    "duplicated time": ("dup_time.csv", "column time_s, row 7"),
    "reversed time": ("reversed.csv", "times must increase strictly"),
    "time jumps back": ("jump_back.csv", "column time_s, row 102"),
    "infinite mag": ("inf.csv", "column mag_x_nT, row 10: infinite value"),
    "minus infinite mag": ("minus_inf.csv", "mag_y_nT, row 11: infinite"),
    "NaN mag": ("nan.csv", "mag_z_nT, row 12: NaN value"),
    "empty cell": ("blank.csv", "roll_deg, row 13: empty value"),
    "text cell": ("text.csv", "pitch_deg, row 14: 'abc' is not a number"),
    "1e30 nT": ("huge_mag.csv", "mag_x_nT, row 5: 1e+30 is outside [-200000, 200000]"),
    "3e5 nT": ("pT_mag.csv", "mag_y_nT, row 6: 300000 is outside"),
    "lat 95": ("lat95.csv", "lat_deg, row 7: 95 is outside [-90, 90]"),
    "lat -90.5": ("lat_south.csv", "lat_deg, row 8: -90.5 is outside"),
    "lon 400": ("lon400.csv", "lon_deg, row 9: 400 is outside [-180, 360]"),
    "lon -181": ("lon_west.csv", "lon_deg, row 10"),
    "infinite time": ("time_inf.csv", "time_s, row 11: infinite value"),
}

CASES: dict[str, tuple[list[str], str]] = {
    f"calibrate {k}": (cal_log(f), needle) for k, (f, needle) in LOG_CASES.items()
}
CASES.update(
    {
        # calibrate: options and the truth
        "calibrate ref 1e30": ([*CAL[:-1], "1e30,0,0", "--out", "{work}/o"], "X 1e+30 nT is beyond"),
        "calibrate ref inf": ([*CAL[:-1], "30000,inf,39000", "--out", "{work}/o"], "Y is infinite"),
        "calibrate ref nan": ([*CAL[:-1], "30000,0,nan", "--out", "{work}/o"], "Z is NaN"),
        "calibrate ref two": ([*CAL[:-1], "1,2", "--out", "{work}/o"], "expected three numbers"),
        "calibrate ref text": ([*CAL[:-1], "a,b,c", "--out", "{work}/o"], "X 'a' is not a number"),
        "calibrate ref zero": ([*CAL[:-1], "0,0,0", "--out", "{work}/o"], "is zero"),
        "calibrate ref -3e5": ([*CAL[:-1], "-3e5,0,1", "--out", "{work}/o"], "X -300000 nT is beyond"),
        "calibrate no reference": (
            ["calibrate", "{in}/log.csv", "--method", "affine", "--out", "{work}/o"],
            "--date",
        ),  # fmt: skip
        "calibrate bad date": (
            ["calibrate", "{in}/log.csv", "--method", "affine", "--date", "2024-13-01", "--out", "{work}/o"],
            "--date",
        ),  # fmt: skip
        "calibrate bad method": (
            ["calibrate", "{in}/log.csv", "--method", "4d", "--out", "{work}/o"],
            "invalid choice: '4d'",
        ),  # fmt: skip
        "calibrate bad model": (
            [
                "calibrate",
                "{in}/log.csv",
                "--method",
                "affine",
                "--date",
                "2024-01-01",
                "--model",
                "WMM1900",
                "--out",
                "{work}/o",
            ],
            "invalid choice",
        ),  # fmt: skip
        "calibrate truth binary": ([*CALO, "--truth", "{in}/binary.csv"], "binary data"),
        "calibrate truth folder": ([*CALO, "--truth", "{in}/a_folder.csv"], "is a folder"),
        "calibrate truth missing": ([*CALO, "--truth", "{in}/nope.csv"], "no such file"),
        "calibrate truth short": ([*CALO, "--truth", "{in}/short_truth.csv"], "100 rows, the log has 3000"),
        "calibrate truth wrong file": ([*CALO, "--truth", "{in}/log.csv"], "missing column"),
        "calibrate truth.json corrupt": ([*CALO, "--truth", "{in}/tj/truth.csv"], "truth.json: not a JSON"),
        "calibrate no out": (CAL, "required: --out"),
        # map
        "map 1e30 F in 1% of rows": (map_of("{in}/cal_huge_F.csv"), "F_nT, row 2: 1e+30 is outside"),
        "map infinite F": (map_of("{in}/cal_inf_F.csv"), "F_nT, row 22: inf is outside"),
        "map lat 95": (map_of("{in}/cal_lat95.csv"), "lat_deg, row 32: 95 is outside"),
        "map reversed time": (map_of("{in}/cal_reversed.csv"), "times must increase strictly"),
        "map semicolon": (map_of("{in}/cal_semicolon.csv"), "semicolon-delimited"),
        "map binary": (map_of("{in}/cal_binary.csv"), "binary data"),
        "map latin-1": (map_of("{in}/latin1.csv"), "is not UTF-8"),
        "map folder": (map_of("{in}/a_folder.csv"), "is a folder"),
        "map missing": (map_of("{in}/nope.csv"), "no such file"),
        "map no lat": (map_of("{in}/cal_no_lat.csv"), "missing column(s) lat_deg"),
        "map second file bad": (
            ["map", "{cal}", "{in}/cal_binary.csv", "--out", "{work}/m"],
            "cal_binary.csv: binary",
        ),
        "map utm zone 99": (map_of("{cal}", "--utm-zone", "99"), "--utm-zone 99: UTM zones are 1 to 60"),
        "map utm zone 0": (map_of("{cal}", "--utm-zone", "0"), "UTM zones are 1 to 60"),
        "map utm zone -3": (map_of("{cal}", "--utm-zone", "-3"), "--utm-zone -3"),
        "map utm zone text": (map_of("{cal}", "--utm-zone", "52N"), "invalid int value"),
        "map resolution 0": (map_of("{cal}", "--resolution-m", "0"), "--resolution-m 0 must be > 0"),
        "map resolution -5": (map_of("{cal}", "--resolution-m", "-5"), "--resolution-m -5 must be > 0"),
        "map resolution inf": (map_of("{cal}", "--resolution-m", "inf"), "--resolution-m inf is not finite"),
        "map resolution nan": (map_of("{cal}", "--resolution-m", "nan"), "--resolution-m nan is not finite"),
        "map mask -1": (map_of("{cal}", "--mask-distance-m", "-1"), "--mask-distance-m -1"),
        "map margin -1": (map_of("{cal}", "--margin-m", "-1"), "--margin-m -1 must be >= 0"),
        "map seed -1": (map_of("{cal}", "--seed", "-1"), "--seed -1"),
        "map bad method": (map_of("{cal}", "--method", "kriging"), "invalid choice: 'kriging'"),
        "map bad kernel": (map_of("{cal}", "--kernel", "rbf"), "invalid choice: 'rbf'"),
        "map truth grid missing": (map_of("{cal}", "--truth-grid", "{in}/nope.nc"), "no such grid file"),
        "map truth grid folder": (map_of("{cal}", "--truth-grid", "{in}/a_folder.csv"), "is a folder"),
        "map truth grid garbage": (
            map_of("{cal}", "--truth-grid", "{in}/grid_garbage.nc"),
            "cannot read as netCDF",
        ),
        # report
        "report run missing": (["report", "{in}/nope", "--out", "{work}/r"], "nope: no such folder"),
        "report run is a file": (
            ["report", "{in}/afile", "--out", "{work}/r"],
            "is a file, expected a folder",
        ),
        "report not a run": (["report", "{in}/foreign", "--out", "{work}/r"], "no metrics.json"),
        "report corrupt metrics": (["report", "{in}/run_badjson", "--out", "{work}/r"], "not valid JSON"),
        "report binary metrics": (["report", "{in}/run_bin", "--out", "{work}/r"], "not UTF-8"),
        "report list metrics": (["report", "{in}/run_list", "--out", "{work}/r"], "expected a JSON object"),
        "report corrupt calibration": (
            ["report", "{in}/run_badcal", "--out", "{work}/r"],
            "calibration.json: line 1: not valid JSON",
        ),  # fmt: skip
        "report map missing": (
            ["report", "{in}/run_ok", "--map", "{in}/nomap", "--out", "{work}/r"],
            "no such folder",
        ),  # fmt: skip
        "report not a map": (
            ["report", "{in}/run_ok", "--map", "{in}/map_none", "--out", "{work}/r"],
            "not a map folder",
        ),  # fmt: skip
        "report corrupt map metrics": (
            ["report", "{in}/run_ok", "--map", "{in}/map_bad", "--out", "{work}/r"],
            "map_metrics.json: line 1: not valid JSON",
        ),  # fmt: skip
        "report good run, out holds it": (["report", "{in}/run_ok", "--out", "{in}"], "holds the input"),
        # run
        "run missing scenario": (["run", "{in}/nope.toml", "--out", "{work}/o"], "no such file"),
        "run scenario folder": (["run", "{in}/a_folder.csv", "--out", "{work}/o"], "is a folder"),
        "run binary scenario": (["run", "{in}/binary.toml", "--out", "{work}/o"], "binary data"),
        "run latin-1 scenario": (["run", "{in}/latin1.toml", "--out", "{work}/o"], "is not UTF-8"),
        "run bad scenario key": (["run", "{in}/badkey.toml", "--out", "{work}/o"], "bogus_table"),
        "run negative seed": (["run", CALM, "--seed", "-1", "--out", "{work}/o"], "--seed -1"),
        "run seed text": (["run", CALM, "--seed", "x", "--out", "{work}/o"], "invalid int value"),
        # sweep
        "sweep seeds 0": (["sweep", CALM, "--seeds", "0", "--out", "{work}/s"], "--seeds 0"),
        "sweep workers 0": (["sweep", CALM, "--workers", "0", "--out", "{work}/s"], "--workers 0"),
        "sweep runs per task 0": (
            ["sweep", CALM, "--runs-per-task", "0", "--out", "{work}/s"],
            "--runs-per-task 0",
        ),
        "sweep bad executor": (["sweep", CALM, "--executor", "mpi", "--out", "{work}/s"], "--executor 'mpi'"),
        "sweep scheduler local": (
            ["sweep", CALM, "--executor", "local", "--scheduler", "tcp://x:1", "--out", "{work}/s"],
            "--scheduler needs --executor dask",
        ),  # fmt: skip
        "sweep bad navigation": (
            ["sweep", CALM, "--navigation", "gps", "--out", "{work}/s"],
            "--navigation 'gps'",
        ),
        "sweep param syntax": (
            ["sweep", CALM, "--param", "control.heading_kp", "--out", "{work}/s"],
            "expected table.key=V1",
        ),
        "sweep param unknown key": (
            ["sweep", CALM, "--param", "control.nope=1", "--out", "{work}/s"],
            "nope",
        ),
        "sweep binary scenario": (["sweep", "{in}/binary.toml", "--out", "{work}/s"], "binary data"),
        "sweep corrupt earlier sweep": (
            ["sweep", CALM, "--out", "{in}/sweep_corrupt"],
            "cannot read the earlier sweep",
        ),  # fmt: skip
        "sweep other scenario": (["sweep", CALM, "--out", "{in}/sweep_other"], "different scenario"),
        # tune
        "tune budget 0": (["tune", CALM, "--budget", "0", "--out", "{work}/t"], "--budget 0"),
        "tune seeds 0": (["tune", CALM, "--seeds", "0", "--out", "{work}/t"], "--seeds 0"),
        "tune bad objective": (["tune", CALM, "--objective", "speed", "--out", "{work}/t"], "speed"),
        "tune bad method": (["tune", CALM, "--method", "bfgs", "--out", "{work}/t"], "--method 'bfgs'"),
        "tune bad navigation": (["tune", CALM, "--navigation", "x", "--out", "{work}/t"], "--navigation 'x'"),
        "tune workers 0": (["tune", CALM, "--workers", "0", "--out", "{work}/t"], "--workers 0"),
        "tune rng seed -1": (["tune", CALM, "--rng-seed", "-1", "--out", "{work}/t"], "--rng-seed -1"),
        "tune latin-1 scenario": (["tune", "{in}/latin1.toml", "--out", "{work}/t"], "is not UTF-8"),
        # field
        "field lat 95": (field("--lat", "95"), "--lat 95 is outside [-90, 90]"),
        "field lat -91": (field("--lat", "-91"), "--lat -91 is outside"),
        "field lon 400": (field("--lon", "400"), "--lon 400 is outside [-180, 360]"),
        "field lat inf": (field("--lat", "inf"), "--lat 'inf' is infinite"),
        "field lat nan": (field("--lat", "nan"), "(NaN)"),
        "field lat text": (field("--lat", "north"), "is not a number"),
        "field alt -inf": (field("--alt-m", "-inf"), "--alt-m '-inf' is infinite"),
        "field alt -5e3": (field("--alt-m", "-5e3"), "-5000"),
        "field bad date": (field("--date", "yesterday"), "yesterday"),
        "field bad model": (field("--model", "X"), "X"),
        # env-eval (its arguments; the environments' own checks are tested elsewhere)
        "env-eval episodes 0": (
            ["env-eval", "asvsim/WaypointTracking-v0", "--episodes", "0"],
            "--episodes 0",
        ),
        "env-eval episodes text": (
            ["env-eval", "asvsim/WaypointTracking-v0", "--episodes", "x"],
            "not an integer",
        ),
        "env-eval seed -1": (["env-eval", "asvsim/WaypointTracking-v0", "--seed", "-1"], "--seed -1"),
        "env-eval unknown env": (["env-eval", "asvsim/Nope-v0"], "ENV_ID 'asvsim/Nope-v0' unknown"),
        "env-eval unknown policy": (
            ["env-eval", "asvsim/WaypointTracking-v0", "--policy", "magic"],
            "'magic'",
        ),
        # demo
        "demo scenarios missing": (
            ["demo", "--scenarios", "{in}/nope", "--out", "{work}/d"],
            "no such folder",
        ),
        "demo scenarios a file": (["demo", "--scenarios", "{in}/afile", "--out", "{work}/d"], "is a file"),
        "demo scenarios lacking tracks": (
            ["demo", "--scenarios", "{in}", "--out", "{work}/d"],
            "jangseong_1",
        ),
        # usage
        "unknown command": (["fly"], "invalid choice: 'fly'"),
    }
)

# --out refused for every command that writes a folder (valid inputs otherwise)
WRITERS = {
    "run": ["run", CALM],
    "calibrate": CAL,
    "map": ["map", "{cal}", "--no-cv"],
    "report": ["report", "{in}/run_ok"],
    "sweep": ["sweep", CALM],
    "tune": ["tune", CALM, "--quiet"],
    "demo": ["demo", "--scenarios", SCEN_DIR],
}
OUT_CASES = {
    "is a file": ("{in}/afile", "exists and is a file, not a folder"),
    "under a file": ("{in}/afile/sub/dir", "afile is a file, not a folder"),
    "foreign folder": ("{in}/foreign", "not written by asvsim (no manifest.json); use --force"),
    "current folder": (".", "is the current folder"),
    "empty": ("", "empty path"),
}
for cmd, argv in WRITERS.items():
    for what, (out, needle) in OUT_CASES.items():
        CASES[f"{cmd} --out {what}"] = ([*argv, "--out", out], needle)
CASES["calibrate --out holds the log"] = ([*CAL, "--out", "{in}", "--force"], "holds the input")
CASES["map --out holds the csv"] = (["map", "{cal}", "--out", "{out}", "--force"], "holds the input")


def expand(argv: list[str], base: Path) -> list[str]:
    subs = {"{in}": str(base / "in"), "{out}": str(base / "out"), "{work}": str(base / "work"),
            "{cal}": str(base / "out" / "cal" / "calibrated.csv")}  # fmt: skip
    out = []
    for a in argv:
        for k, v in subs.items():
            a = a.replace(k, v)
        out.append(a)
    return out


def test_the_matrix_is_large():
    assert len(CASES) >= 100


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_exits_2_one_line_nothing_written(case, base, capsys, monkeypatch):
    argv, needle = CASES[case]
    argv = expand(argv, base)
    monkeypatch.chdir(base / "work")
    before = snapshot(base)
    code, err = call(argv, capsys)
    lines = err.strip().splitlines()
    assert code == 2, (case, err)
    assert len(lines) == 1, (case, err)
    assert lines[0].startswith(f"asvsim {argv[0]}: error: ") or argv == ["fly"], (case, err)
    assert needle in lines[0], (case, err)
    assert "np.float64" not in err and "array(" not in err, err
    assert snapshot(base) == before, case


@pytest.mark.parametrize("cmd", list(WRITERS))
def test_unwritable_out_is_refused(cmd, base, capsys, monkeypatch):
    """As root a read-only folder is writable, so the permission test stands in os.access."""
    import asvsim.io

    monkeypatch.setattr(asvsim.io.os, "access", lambda *a, **k: False)
    monkeypatch.chdir(base / "work")
    before = snapshot(base)
    code, err = call(expand([*WRITERS[cmd], "--out", "{work}/new/o"], base), capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "permission denied" in err
    assert snapshot(base) == before


def test_calibrate_methods_listed_literally_agree():
    from asvsim.calibration import METHODS
    from asvsim.commands.calibrate import CALIBRATION_METHODS as CLI_METHODS

    assert tuple(METHODS) == CLI_METHODS


# -- inputs that are fine although unusual -----------------------------------------------------------
@pytest.mark.parametrize("name", ["bom.csv", "crlf.csv"])
def test_bom_and_crlf_logs_read_as_the_plain_one(name, base, capsys):
    plain = read_table(base / "in" / "log.csv", ("time_s", "mag_x_nT"))
    other = read_table(base / "in" / name, ("time_s", "mag_x_nT"))
    assert list(other) == list(plain)
    for k in plain:
        np.testing.assert_array_equal(other[k], plain[k])
    out = base / "work" / f"cal_{name}"
    code, err = call(expand([*CAL[:1], f"{{in}}/{name}", *CAL[2:], "--out", str(out)], base), capsys)
    assert code == 0, err
    (out / MANIFEST_NAME).unlink()
    for p in sorted(out.rglob("*"), reverse=True):
        p.unlink() if p.is_file() else p.rmdir()
    out.rmdir()


def test_negative_numbers_are_option_values(capsys):
    code, err = call(
        ["field", "--lat", "-33.9", "--lon", "18.4", "--alt-m", "-5", "--date", "2025-01-01"], capsys
    )
    assert code == 0, err


# -- whole outputs or none ---------------------------------------------------------------------------
def listing(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def leftovers(parent: Path) -> list[str]:
    return [p.name for p in parent.iterdir() if p.name.startswith(".")]


@pytest.fixture
def cal_setup(base, tmp_path):
    """A complete calibrate folder (old) to re-run over, and the arguments of a new run."""
    out = tmp_path / "cal"
    args = expand([*CAL, "--out", str(out)], base)
    assert main(args) == 0
    return out, args


def test_manifest_lists_every_file_with_checksums(cal_setup):
    import hashlib

    out, args = cal_setup
    man = json.loads((out / MANIFEST_NAME).read_text())
    assert man["command"] == ["asvsim", *args] and man["asvsim"]
    files = {f["path"]: f for f in man["files"]}
    on_disk = {k for k in listing(out) if k != MANIFEST_NAME}
    assert set(files) == on_disk and "calibrated.csv" in files
    for rel, f in files.items():
        data = (out / rel).read_bytes()
        assert f["sha256"] == hashlib.sha256(data).hexdigest() and f["bytes"] == len(data)


def _interrupt_after(monkeypatch, module, name: str, calls: int = 1):
    """Make ``module.name`` raise KeyboardInterrupt after its ``calls``-th call has completed."""
    real = getattr(module, name)
    count = {"n": 0}

    def wrapper(*a, **k):
        result = real(*a, **k)
        count["n"] += 1
        if count["n"] >= calls:
            raise KeyboardInterrupt
        return result

    monkeypatch.setattr(module, name, wrapper)


@pytest.mark.parametrize(
    "where",
    ["first file (calibrated.csv)", "a figure", "the manifest, just before the rename", "the swap"],
)
def test_interrupted_rerun_leaves_the_complete_old_folder(where, cal_setup, base, capsys, monkeypatch):
    import asvsim.figure
    import asvsim.io

    out, args = cal_setup
    old = listing(out)
    args = [a if a != "affine" else "3d" for a in args]  # a run that would write other bytes
    if where.startswith("first"):
        import asvsim.data.table

        _interrupt_after(monkeypatch, asvsim.data.table, "write_table")
    elif where == "a figure":
        _interrupt_after(monkeypatch, asvsim.figure, "save_figure", 2)
    elif where.startswith("the manifest"):
        _interrupt_after(monkeypatch, asvsim.io, "write_manifest")
    else:
        real = os.rename
        n = {"k": 0}

        def rename(a, b):  # interrupted between moving the old folder aside and the new one in
            n["k"] += 1
            if n["k"] == 2:
                raise KeyboardInterrupt
            return real(a, b)

        monkeypatch.setattr(asvsim.io.os, "rename", rename)
    code, err = call(args, capsys)
    assert code == 130 and "interrupted" in err
    assert listing(out) == old, where
    assert leftovers(out.parent) == []


@pytest.mark.parametrize("calls", [1, 3])
def test_interrupted_first_run_leaves_nothing(calls, base, tmp_path, capsys, monkeypatch):
    """Interrupted after the first (or third) file is complete: no folder, no parents made for it."""
    import contextlib

    import asvsim.io

    real = asvsim.io.atomic_path
    count = {"n": 0}

    @contextlib.contextmanager
    def atomic_path(path):
        with real(path) as tmp:
            yield tmp
        count["n"] += 1
        if count["n"] >= calls:
            raise KeyboardInterrupt

    monkeypatch.setattr(asvsim.io, "atomic_path", atomic_path)
    out = tmp_path / "deep" / "er" / "cal"
    code, err = call(expand([*CAL, "--out", str(out)], base), capsys)
    assert code == 130
    assert not (tmp_path / "deep").exists()  # nor the parents made for it
    assert leftovers(tmp_path) == []


def test_complete_rerun_replaces_an_asvsim_folder_as_a_whole(cal_setup, capsys):
    out, args = cal_setup
    (out / "stale.txt").write_text("from an older run")
    (out / "figures" / "old.png").write_bytes(b"x")
    code, err = call(args, capsys)
    assert code == 0, err
    assert not (out / "stale.txt").exists() and not (out / "figures" / "old.png").exists()
    man = json.loads((out / MANIFEST_NAME).read_text())
    assert {f["path"] for f in man["files"]} == {k for k in listing(out) if k != MANIFEST_NAME}
    assert leftovers(out.parent) == []


def test_foreign_folder_needs_force(base, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    args = expand([*CAL, "--out", str(out)], base)
    code, err = call(args, capsys)
    assert code == 2 and "--force" in err and (out / "notes.txt").read_text() == "keep me"
    code, err = call([*args, "--force"], capsys)
    assert code == 0, err
    assert not (out / "notes.txt").exists() and (out / MANIFEST_NAME).is_file()


def test_empty_existing_folder_is_used(base, tmp_path, capsys):
    out = tmp_path / "empty"
    out.mkdir()
    code, err = call(expand([*CAL, "--out", str(out)], base), capsys)
    assert code == 0, err and (out / "calibrated.csv").is_file()


@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory) -> Path:
    """calm_lawnmower cut to 30 s, without its [world] (no sensors: fast)."""
    from asvsim.mission.scenario import Scenario
    from asvsim.mission.toml_io import dumps

    base = Scenario.load(CALM)
    raw = {k: v for k, v in base.raw.items() if k != "world"}
    raw["scenario"] = {**raw["scenario"], "max_duration_s": 30.0, "name": "short"}
    path = tmp_path_factory.mktemp("scen") / "short.toml"
    path.write_text(dumps(raw))
    return path


@pytest.mark.parametrize("calls", [1, 2])
def test_interrupted_run_leaves_the_old_folder_or_nothing(
    calls, short_scenario, tmp_path, capsys, monkeypatch
):
    """`asvsim run` stopped after its first (track.csv) or second file: over a complete folder
    the old one is left whole; into a new folder nothing is left."""
    import asvsim.data.table
    import asvsim.io

    out = tmp_path / "run"
    assert main(["run", str(short_scenario), "--out", str(out), "--quiet"]) == 0
    old = listing(out)
    with monkeypatch.context() as m:
        real = asvsim.io.atomic_path
        count = {"n": 0}

        import contextlib

        @contextlib.contextmanager
        def atomic_path(path):
            with real(path) as tmp:
                yield tmp
            count["n"] += 1
            if count["n"] >= calls:
                raise KeyboardInterrupt

        m.setattr(asvsim.io, "atomic_path", atomic_path)
        code, err = call(["run", str(short_scenario), "--out", str(out), "--seed", "7", "--quiet"], capsys)
        assert code == 130 and listing(out) == old
        count["n"] = 0
        code, err = call(["run", str(short_scenario), "--out", str(tmp_path / "new"), "--quiet"], capsys)
        assert code == 130 and not (tmp_path / "new").exists()
    assert leftovers(tmp_path) == []
    # a complete re-run replaces the folder whole: a file the new run does not write is gone
    (out / "figures" / "from_an_older_version.png").write_bytes(b"x")
    assert main(["run", str(short_scenario), "--out", str(out), "--seed", "7", "--quiet"]) == 0
    assert not (out / "figures" / "from_an_older_version.png").exists()
    man = json.loads((out / MANIFEST_NAME).read_text())
    assert "--seed" in man["command"] and {f["path"] for f in man["files"]} == set(listing(out)) - {
        MANIFEST_NAME
    }


def test_sweep_resumes_through_the_cli_and_replaces_the_folder_whole(short_scenario, tmp_path, capsys):
    out = tmp_path / "sweep"
    args = [
        "sweep",
        str(short_scenario),
        "--navigation",
        "perfect",
        "--workers",
        "1",
        "--quiet",
        "--out",
        str(out),
    ]
    assert main([*args, "--param", "control.heading_kp=300"]) == 0
    first = (out / "sweep.csv").read_text().splitlines()
    assert len(first) == 2 and (out / MANIFEST_NAME).is_file()
    code, err = call([*args, "--param", "control.heading_kp=300,400"], capsys)
    assert code == 0, err
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 3 and rows[1] == first[1]  # the finished row kept, not run again
    assert leftovers(tmp_path) == []


@pytest.mark.slow
def test_demo_writes_one_whole_folder_with_a_manifest_in_each_output(tmp_path, monkeypatch, capsys):
    """Two Jangseong tracks cut to 400 s, one calibration and one map method (about 2 minutes)."""
    import hashlib

    import asvsim.commands.demo as demo
    from asvsim.mission.scenario import Scenario
    from asvsim.mission.toml_io import dumps

    monkeypatch.setattr(demo, "TRACKS", ("jangseong_1", "jangseong_2"))
    monkeypatch.setattr(demo, "CAL_METHODS", ("affine",))
    monkeypatch.setattr(demo, "MAP_METHODS", ("linear",))
    scen = tmp_path / "scen"
    scen.mkdir()
    for n in demo.TRACKS:
        raw = dict(Scenario.load(ROOT / "scenarios" / f"{n}.toml").raw)
        raw["scenario"] = {**raw["scenario"], "max_duration_s": 400.0}
        raw["mission"] = {
            **raw["mission"],
            "plan": str((ROOT / "scenarios" / raw["mission"]["plan"]).resolve()),
        }
        (scen / f"{n}.toml").write_text(dumps(raw))
    out = tmp_path / "demo"
    assert main(["demo", "--scenarios", str(scen), "--out", str(out)]) == 0, capsys.readouterr().err
    manifests = sorted(str(p.parent.relative_to(out)) for p in out.rglob(MANIFEST_NAME))
    runs = [f"runs/jangseong_{i}{sub}" for i in (1, 2) for sub in ("", "/calibration/affine")]
    assert manifests == [".", "map/linear", "qc", "report", *runs]
    for m in out.rglob(MANIFEST_NAME):
        for f in json.loads(m.read_text())["files"]:
            assert hashlib.sha256((m.parent / f["path"]).read_bytes()).hexdigest() == f["sha256"]
    assert ".partial" not in (out / "report" / "report.md").read_text()
    assert leftovers(tmp_path) == []
