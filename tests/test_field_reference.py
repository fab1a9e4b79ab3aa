"""Core-field models against their official test values, shapes, dates, errors and the CLI."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asvsim.cli import main
from asvsim.errors import FieldModelError, ModelValidityError
from asvsim.field import MODEL_CHOICES, MODELS, decimal_year, model_validity, reference_field, resolve_model
from asvsim.frames import field_elements

# Official NOAA/BGS test values, published with each release (WMMyyyytestvalues.pdf):
# decimal year, height above the ellipsoid (km), geodetic lat, lon, X, Y, Z (nT).
WMM2025_TEST_VALUES = [
    (2025.0, 0.0, 80.0, 0.0, 6521.6, 145.9, 54791.5),
    (2025.0, 0.0, 0.0, 120.0, 39677.8, -109.6, -10580.2),
    (2025.0, 0.0, -80.0, 240.0, 6117.5, 15751.9, -52022.5),
    (2025.0, 100.0, 80.0, 0.0, 6216.0, 92.4, 52598.8),
    (2025.0, 100.0, 0.0, 120.0, 37688.6, -96.2, -10152.1),
    (2025.0, 100.0, -80.0, 240.0, 5907.6, 14780.3, -49540.7),
    (2027.5, 0.0, 80.0, 0.0, 6500.8, 294.5, 54869.4),
    (2027.5, 0.0, 0.0, 120.0, 39701.6, -167.4, -10381.8),
    (2027.5, 0.0, -80.0, 240.0, 6200.7, 15730.3, -51783.7),
    (2027.5, 100.0, 80.0, 0.0, 6196.7, 233.8, 52670.5),
    (2027.5, 100.0, 0.0, 120.0, 37711.5, -148.7, -9969.8),
    (2027.5, 100.0, -80.0, 240.0, 5984.0, 14760.1, -49317.7),
]
WMM2020_TEST_VALUES = [
    (2020.0, 0.0, 80.0, 0.0, 6570.4, -146.3, 54606.0),
    (2020.0, 0.0, 0.0, 120.0, 39624.3, 109.9, -10932.5),
    (2020.0, 100.0, -80.0, 240.0, 5744.9, 14799.5, -49969.4),
    (2022.5, 0.0, 80.0, 0.0, 6529.9, 1.1, 54713.4),
    (2022.5, 100.0, 0.0, 120.0, 37694.0, -35.3, -10362.0),
    (2022.5, 0.0, -80.0, 240.0, 6016.5, 15776.7, -52251.6),
]
# WMM2015, the original release of December 2014 (WMM2015testvalues.pdf).
WMM2015_TEST_VALUES = [
    (2015.0, 0.0, 80.0, 0.0, 6627.1, -445.9, 54432.3),
    (2015.0, 0.0, 0.0, 120.0, 39518.2, 392.9, -11252.4),
    (2015.0, 100.0, -80.0, 240.0, 5613.1, 14791.5, -50378.6),
    (2017.5, 0.0, -80.0, 240.0, 5873.8, 15781.4, -52687.9),
    (2017.5, 100.0, 80.0, 0.0, 6290.5, -348.5, 52292.7),
    (2017.5, 100.0, 0.0, 120.0, 37585.5, 209.5, -10564.2),
]
# WMM2015v2, the out-of-cycle revision of 2019 (WMM2015v2testvalues.pdf).
WMM2015V2_TEST_VALUES = [
    (2015.0, 0.0, 80.0, 0.0, 6636.6, -451.9, 54408.9),
    (2015.0, 100.0, 0.0, 120.0, 37538.1, 351.1, -10751.1),
    (2015.0, 100.0, -80.0, 240.0, 5612.2, 14789.3, -50385.8),
    (2017.5, 0.0, -80.0, 240.0, 5864.6, 15764.1, -52706.1),
    (2017.5, 100.0, 80.0, 0.0, 6294.3, -331.1, 52337.8),
    (2017.5, 0.0, 0.0, 120.0, 39569.4, 252.3, -11067.9),
]
# WMM2010 (WMM2010testvalues.pdf).
WMM2010_TEST_VALUES = [
    (2010.0, 0.0, 80.0, 0.0, 6649.5, -714.6, 54346.2),
    (2010.0, 100.0, 0.0, 120.0, 37452.0, 611.9, -11180.8),
    (2010.0, 0.0, -80.0, 240.0, 5657.7, 15727.3, -53407.5),
    (2012.5, 0.0, 0.0, 120.0, 39423.9, 608.1, -11540.5),
    (2012.5, 100.0, -80.0, 240.0, 5535.5, 14765.4, -50625.9),
    (2012.5, 100.0, 80.0, 0.0, 6340.9, -625.1, 52261.9),
]
# The published values are rounded to 0.1 nT.
WMM_TOL_NT = 0.1

# WMMHR2025, the high-resolution WMM to degree 133 (WMMHR2025 test values, given to 1e-6
# nT): pygeomag agrees to a few 1e-4 nT, the tolerance below is 1e-3 nT. Includes the
# 89 N point near the pole, a point at sea level and heights up to 98 km.
WMMHR2025_TEST_VALUES = [
    (2025.0, 28.0, 89.0, -121.0, -316.211505, -1493.255880, 56107.758937),
    (2025.0, 65.0, 43.0, 93.0, 24298.772442, 216.069098, 50070.428631),
    (2025.5, 50.0, -70.0, -133.0, 9034.587760, 14007.245126, -51073.177843),
    (2027.5, 0.0, -13.0, -59.0, 21387.766379, -6684.222433, -6084.836918),
    (2027.5, 98.0, -5.0, 159.0, 33552.693430, 4609.534473, -14522.371501),
    (2028.0, 75.0, 79.0, 125.0, 2440.662196, -828.428933, 57281.211002),
]
WMMHR_TOL_NT = 1e-3

# IGRF-14 synthesis values of the IAGA reference program igrf14syn (geodetic input):
# decimal year, height (km), colatitude (deg), east longitude (deg), X, Y, Z (nT).
IGRF14_TEST_VALUES = [
    (2012.2, 77.18, 4.81, 190.69, 750.03774, 394.68103, 55395.16588),
    (1990.6, 34.18, 34.51, 24.06, 16779.17251, 1244.60056, 46474.73203),
    (2022.1, 829.10, 46.47, 114.85, 17590.40262, -1731.07191, 33147.28408),
    (2027.9, 139.86, 45.06, 138.29, 23759.41728, -4335.97718, 42511.80742),
    (1923.1, 28.67, 44.61, 28.77, 22141.72136, -93.49024, 39125.76146),
]
# Dates there are decimal years; converting to calendar dates costs a few hundredths of nT.
IGRF_TOL_NT = 0.3


@pytest.mark.parametrize(
    ("model", "rows"),
    [
        ("WMM2025", WMM2025_TEST_VALUES),
        ("WMM2020", WMM2020_TEST_VALUES),
        ("WMM2015v2", WMM2015V2_TEST_VALUES),
        ("WMM2015", WMM2015_TEST_VALUES),
        ("WMM2010", WMM2010_TEST_VALUES),
        ("WMMHR2025", WMMHR2025_TEST_VALUES),
    ],
)
def test_wmm_official_test_values(model, rows):
    tol = WMMHR_TOL_NT if model == "WMMHR2025" else WMM_TOL_NT
    for year, h_km, lat, lon, x, y, z in rows:
        b = reference_field(lat, lon, h_km * 1000.0, year, model=model)
        np.testing.assert_allclose(b, [x, y, z], atol=tol, err_msg=f"{model} {year} {lat} {lon}")


def test_wmm2015_is_the_original_release_not_v2():
    # The two WMM2015 tables differ by 5-50 nT: each model meets only its own.
    a = reference_field(80.0, 0.0, 0.0, 2017.5, model="WMM2015")
    b = reference_field(80.0, 0.0, 0.0, 2017.5, model="WMM2015v2")
    np.testing.assert_allclose(a, [6599.4, -317.1, 54459.2], atol=WMM_TOL_NT)
    np.testing.assert_allclose(b, [6605.2, -298.7, 54506.3], atol=WMM_TOL_NT)
    assert np.max(np.abs(a - b)) > 40.0


# Jung et al. (IEEE Access 2018), Table 3: the reference field at Lake Jangseong on the
# survey day, from WMM2015 (the release in force then). N, E, D (down), H, F in nT.
JANGSEONG = (35.358389, 126.821583, 0.0, "2018-05-25")
PAPER_TABLE3 = {"N": 30625.7, "E": -4193.5, "D": 39291.1, "H": 30911.5, "F": 49993.1}


def test_auto_reproduces_paper_table3_at_jangseong():
    assert resolve_model("auto", JANGSEONG[3]) == "WMM2015"
    b = reference_field(*JANGSEONG, "auto")
    got = {"N": b[0], "E": b[1], "D": b[2], "H": float(np.hypot(b[0], b[1])), "F": float(np.linalg.norm(b))}
    for k, want in PAPER_TABLE3.items():
        assert got[k] == pytest.approx(want, abs=1.0), k
    # WMM2015v2 (2019) is tens of nT away there: the paper's numbers need the original.
    v2 = reference_field(*JANGSEONG, "WMM2015v2")
    assert 30.0 < np.max(np.abs(v2 - b)) < 100.0
    assert abs(v2[0] - PAPER_TABLE3["N"]) > 30.0


@pytest.mark.parametrize(
    ("date", "want"),
    [
        ("2009-12-31", "IGRF14"),
        ("2010-01-01", "WMM2010"),
        ("2014-12-31", "WMM2010"),
        (2015.0, "WMM2015"),
        ("2018-05-25", "WMM2015"),
        ("2019-12-31", "WMM2015"),
        ("2020-01-01", "WMM2020"),
        ("2024-12-31", "WMM2020"),
        ("2025-01-01", "WMM2025"),
        (2030.0, "WMM2025"),
        (2030.5, "IGRF14"),
        ("1950-06-01", "IGRF14"),
    ],
)
def test_auto_picks_the_wmm_valid_at_the_date(date, want):
    assert resolve_model("auto", date) == want
    if want != "IGRF14" or decimal_year(date) <= 2030.0:
        np.testing.assert_array_equal(
            reference_field(35.0, 127.0, 0.0, date, "auto"), reference_field(35.0, 127.0, 0.0, date, want)
        )


def test_resolve_names_and_aliases():
    assert resolve_model("IGRF", 2026.0) == "IGRF14"
    assert resolve_model("WMM2015v2", 2018.0) == "WMM2015v2"
    assert MODEL_CHOICES == ("auto", *MODELS)
    assert set(MODELS) == {
        "WMM2010", "WMM2015", "WMM2015v2", "WMM2020", "WMM2025", "WMMHR2025", "IGRF13", "IGRF14", "IGRF",
    }  # fmt: skip
    np.testing.assert_array_equal(
        reference_field(35.0, 127.0, 0.0, 2026.0, "IGRF"), reference_field(35.0, 127.0, 0.0, 2026.0, "IGRF14")
    )
    with pytest.raises(FieldModelError, match="unknown field model"):
        resolve_model("WMM2005", 2006.0)


def test_auto_outside_igrf_raises_or_extrapolates():
    with pytest.raises(ModelValidityError, match="IGRF14"):
        reference_field(35.0, 127.0, 0.0, 2031.0)
    b = reference_field(35.0, 127.0, 0.0, 2031.0, allow_extrapolation=True)
    want = reference_field(35.0, 127.0, 0.0, 2031.0, "IGRF14", allow_extrapolation=True)
    np.testing.assert_array_equal(b, want)


def test_wmm2025_test_value_at_altitude_vectorised():
    # WMM2025_TestValues.txt: 2025.0, 65 km, 43 N, 93 E, and the table above, in one call.
    rows = WMM2025_TEST_VALUES[:6]
    lat = [r[2] for r in rows] + [43.0]
    lon = [r[3] for r in rows] + [93.0]
    alt = [r[1] * 1000.0 for r in rows] + [65e3]
    b = reference_field(lat, lon, alt, 2025.0)
    want = np.array([r[4:] for r in rows] + [(24299.852822, 210.517066, 50037.923998)])
    assert b.shape == (7, 3)
    np.testing.assert_allclose(b, want, atol=WMM_TOL_NT)


def test_igrf_against_reference_program():
    for year, h_km, colat, lon, x, y, z in IGRF14_TEST_VALUES:
        b = reference_field(90.0 - colat, lon, h_km * 1000.0, year, model="IGRF14")
        np.testing.assert_allclose(b, [x, y, z], atol=IGRF_TOL_NT, err_msg=f"IGRF {year}")


def test_igrf13_equals_igrf14_where_their_definitive_models_agree():
    # IGRF-13 and IGRF-14 share every coefficient before 2015 (IGRF-14 changed only the
    # 2015 interval onwards): the igrf14syn values before 2015 hold for IGRF13 as well.
    for year, h_km, colat, lon, x, y, z in IGRF14_TEST_VALUES:
        if year < 2015.0:
            b = reference_field(90.0 - colat, lon, h_km * 1000.0, year, model="IGRF13")
            np.testing.assert_allclose(b, [x, y, z], atol=IGRF_TOL_NT, err_msg=f"IGRF13 {year}")
    # ... and they differ after 2020, where IGRF-13 had a forecast and IGRF-14 a definitive model
    a = reference_field(35.0, 127.0, 0.0, 2024.0, "IGRF13")
    b = reference_field(35.0, 127.0, 0.0, 2024.0, "IGRF14")
    assert 1.0 < np.max(np.abs(a - b)) < 300.0


def test_igrf_and_wmm_agree_to_model_accuracy():
    # Two independent models of the same core field: a few hundred nT at most.
    lat, lon = np.array([35.3, -33.9, 60.4, 0.0]), np.array([126.8, 151.2, 5.3, -30.0])
    a = reference_field(lat, lon, 0.0, dt.date(2026, 3, 1), "WMM2025")
    b = reference_field(lat, lon, 0.0, dt.date(2026, 3, 1), "IGRF")
    assert np.max(np.abs(a - b)) < 300.0


def test_shapes():
    assert reference_field(35.0, 127.0, 0.0, 2026.0).shape == (3,)
    assert reference_field([35.0], [127.0], 0.0, 2026.0).shape == (1, 3)
    assert reference_field(np.full(4, 35.0), 127.0, [0, 10, 20, 30], 2026.0).shape == (4, 3)
    assert reference_field([35.0, 36.0], [127.0, 128.0], 0.0, 2026.0, model="IGRF").shape == (2, 3)
    assert reference_field(35.0, 127.0, 0.0, 2026.0, model="IGRF").shape == (3,)


def test_date_forms_agree():
    ref = reference_field(35.0, 127.0, 0.0, decimal_year(dt.date(2026, 7, 2)))
    for d in (dt.date(2026, 7, 2), dt.datetime(2026, 7, 2), "2026-07-02", "2026-07-02T00:00:00"):
        np.testing.assert_array_equal(reference_field(35.0, 127.0, 0.0, d), ref)
    assert decimal_year(dt.date(2020, 7, 2)) == pytest.approx(2020.5)  # leap year: day 183 of 366
    assert decimal_year(dt.datetime(2025, 1, 1, 12)) == pytest.approx(2025.0 + 0.5 / 365)
    assert decimal_year("2025.25") == 2025.25


@pytest.mark.parametrize("model", MODELS)
def test_out_of_validity_raises_one_line_naming_range(model):
    lo, hi = model_validity(model)
    with pytest.raises(FieldModelError) as exc:
        reference_field(35.0, 127.0, 0.0, hi + 1.0, model=model)
    msg = str(exc.value)
    assert model in msg and f"{lo:.1f}" in msg and f"{hi:.1f}" in msg and f"{hi + 1:.4f}" in msg
    assert "\n" not in msg


@pytest.mark.parametrize("model", MODELS)
def test_extrapolation_on_request(model):
    lo, hi = model_validity(model)
    inside = reference_field(35.0, 127.0, 0.0, hi, model=model)
    outside = reference_field(35.0, 127.0, 0.0, hi + 0.5, model=model, allow_extrapolation=True)
    assert np.all(np.isfinite(outside))
    # half a year of secular variation: well under 100 nT anywhere
    assert 0.0 < np.max(np.abs(outside - inside)) < 100.0


def test_bad_model_and_positions():
    with pytest.raises(FieldModelError, match="allowed: auto, WMM2010, WMM2015, WMM2015v2, WMM2020"):
        reference_field(35.0, 127.0, 0.0, 2026.0, model="WMM2005")
    with pytest.raises(FieldModelError, match="lat_deg"):
        reference_field(95.0, 127.0, 0.0, 2026.0)
    with pytest.raises(FieldModelError, match="alt_m"):
        reference_field(35.0, 127.0, -5000.0, 2026.0)
    with pytest.raises(FieldModelError, match="finite"):
        reference_field(np.nan, 127.0, 0.0, 2026.0)
    with pytest.raises(FieldModelError, match="date"):
        reference_field(35.0, 127.0, 0.0, "next tuesday")
    with pytest.raises(FieldModelError, match="needs a date"):
        reference_field(35.0, 127.0)


@settings(max_examples=25, deadline=None)
@given(
    lat=st.floats(-89.0, 89.0),
    lon=st.floats(-180.0, 179.9),
    year=st.floats(2025.0, 2030.0),
)
def test_property_field_physical_and_longitude_periodic(lat, lon, year):
    b = reference_field(lat, lon, 0.0, year)
    f = float(np.linalg.norm(b))
    assert 20_000.0 < f < 70_000.0  # the main field at the surface is 22-67 uT
    np.testing.assert_allclose(reference_field(lat, lon + 360.0, 0.0, year), b, atol=1e-6)
    # the vertical component points down in the north magnetic hemisphere, up in the south
    if lat > 60.0:
        assert b[2] > 0
    if lat < -60.0:
        assert b[2] < 0


def test_cli_prints_elements(capsys):
    assert main(["field", "--lat", "80", "--lon", "0", "--date", "2025-01-01"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    values = dict(line.split(" = ") for line in out)
    assert list(values) == ["model", "X_nT", "Y_nT", "Z_nT", "H_nT", "F_nT", "D_deg", "I_deg"]
    assert values["model"] == "WMM2025"  # auto on 2025-01-01
    el = field_elements(reference_field(80.0, 0.0, 0.0, dt.date(2025, 1, 1)))
    assert float(values["X_nT"]) == pytest.approx(6521.6, abs=0.05)
    assert float(values["F_nT"]) == pytest.approx(float(el["F"]), abs=0.05)
    assert float(values["D_deg"]) == pytest.approx(np.degrees(el["D"]), abs=1e-3)
    assert float(values["I_deg"]) == pytest.approx(np.degrees(el["I"]), abs=1e-3)


def test_cli_model_and_altitude(capsys):
    assert (
        main(
            [
                "field",
                "--lat",
                "-33.9",
                "--lon",
                "151.2",
                "--alt-m",
                "100",
                "--date",
                "1990-06-01",
                "--model",
                "IGRF",
            ]
        )
        == 0
    )
    values = dict(line.split(" = ") for line in capsys.readouterr().out.strip().splitlines())
    b = reference_field(-33.9, 151.2, 100.0, dt.date(1990, 6, 1), "IGRF")
    assert float(values["Z_nT"]) == pytest.approx(b[2], abs=0.05)
    assert values["model"] == "IGRF14"


def test_cli_reproduces_paper_table3(capsys):
    lat, lon, _, date = JANGSEONG
    assert main(["field", "--lat", str(lat), "--lon", str(lon), "--date", date]) == 0
    values = dict(line.split(" = ") for line in capsys.readouterr().out.strip().splitlines())
    assert values["model"] == "WMM2015"
    for key, name in (("X_nT", "N"), ("Y_nT", "E"), ("Z_nT", "D"), ("H_nT", "H"), ("F_nT", "F")):
        assert float(values[key]) == pytest.approx(PAPER_TABLE3[name], abs=1.0), key


@pytest.mark.parametrize("model", MODEL_CHOICES)
def test_cli_accepts_every_model(capsys, model):
    date = "2024-06-01" if model == "IGRF13" else "2027-06-01"
    if model.startswith("WMM") and model not in ("WMM2025", "WMMHR2025"):
        date = f"{int(model[3:7]) + 2}-06-01"
    assert main(["field", "--lat", "35", "--lon", "127", "--date", date, "--model", model]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first == f"model = {resolve_model(model, date)}"


def test_cli_out_of_validity_advises_only_its_own_flags(capsys):
    assert main(["field", "--lat", "10", "--lon", "0", "--date", "2024-01-01", "--model", "WMM2025"]) == 2
    err = capsys.readouterr().err
    assert "--allow-extrapolation" in err and "--model auto" in err
    assert "allow_extrapolation" not in err
    # ... and the flag it advises works
    argv = ["field", "--lat", "10", "--lon", "0", "--date", "2024-01-01", "--model", "WMM2025"]
    assert main([*argv, "--allow-extrapolation"]) == 0


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--lat", "abc", "--lon", "0", "--date", "2025-01-01"], "--lat"),
        (["--lat", "10", "--lon", "0", "--date", "2025-02-30"], "date"),
        (["--lat", "10", "--lon", "0", "--date", "2031-01-01"], "IGRF14"),
        (["--lat", "10", "--lon", "0", "--date", "2031-01-01", "--model", "WMM2025"], "WMM2025"),
        (["--lat", "10", "--lon", "0", "--date", "2025-01-01", "--model", "XYZ"], "allowed"),
        (["--lat", "100", "--lon", "0", "--date", "2025-01-01"], "--lat 100 is outside [-90, 90]"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(capsys, argv, needle):
    assert main(["field", *argv]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]
