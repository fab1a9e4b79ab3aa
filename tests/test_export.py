"""Deliverables out: GeoTIFFs of a map (read back with rasterio) and Geosoft XYZ of a calibrated log
(read back with a parser written here from the format description).

Known answers: a map of a plane field gridded linearly is the plane itself, so every GeoTIFF pixel
must hold the plane's value at the pixel centre rasterio computes from the file's geotransform
(a flipped row order or a half-cell shift fails this); the XYZ channels are recomputed here from
the CSV columns and pyproj directly.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from asvsim.cli import main
from asvsim.data import read_grid
from asvsim.geo import UTMProjection
from asvsim.mapping.product import build_map, write_map

rasterio = pytest.importorskip("rasterio")

E0, N0 = 337000.0, 3914000.0  # UTM 52N, near the Jangseong site
PLANE = (50000.0, 0.05, -0.02)  # F = a + b (e - E0) + c (n - N0), nT


def run_cli(argv, capsys):
    capsys.readouterr()
    code = main([str(a) for a in argv])
    return code, capsys.readouterr()


def plane(e, n):
    a, b, c = PLANE
    return a + b * (np.asarray(e) - E0) + c * (np.asarray(n) - N0)


@pytest.fixture(scope="module")
def map_dir(tmp_path_factory) -> Path:
    """A small linear map of a plane field over five north-south lines (about a second)."""
    lines = []
    for k in range(5):
        nn = np.linspace(0.0, 100.0, 60)
        lines.append(np.column_stack([np.full_like(nn, 10.0 + 20.0 * k), nn if k % 2 == 0 else nn[::-1]]))
    xy = np.vstack(lines)
    e, n = xy[:, 0] + E0, xy[:, 1] + N0
    ds = build_map(
        e, n, plane(e, n), -7.0 + 0.001 * xy[:, 0], 53.0 + 0.001 * xy[:, 1],
        utm=UTMProjection(52, True), method="linear", resolution_m=5.0,
    )  # fmt: skip
    d = tmp_path_factory.mktemp("map")
    write_map(ds, d / "map.nc")
    return d


def test_geotiffs_have_the_maps_crs_transform_values_and_nodata(map_dir, tmp_path, capsys):
    out = tmp_path / "tif"
    code, io = run_cli(["export", map_dir, "--geotiff", out], capsys)
    assert code == 0, io.err
    ds = read_grid(map_dir / "map.nc")
    names = ["F_nT", "F_std_nT", "anomaly_nT", "D_deg", "D_std_deg", "I_deg", "I_std_deg"]
    assert sorted(p.name for p in out.iterdir()) == sorted([f"{v}.tif" for v in names] + ["manifest.json"])
    e, n = ds["easting_m"].values, ds["northing_m"].values
    dx, dy = e[1] - e[0], n[1] - n[0]
    mask = ds["mask"].values == 1
    for v in names:
        with rasterio.open(out / f"{v}.tif") as src:
            assert src.crs.to_epsg() == 32652 == ds.attrs["epsg"]
            assert (src.width, src.height, src.count) == (e.size, n.size, 1)
            t = src.transform
            assert t.a == pytest.approx(dx) and t.e == pytest.approx(-dy) and t.b == 0 and t.d == 0
            # centre of pixel (0, 0): the first easting, the last (northernmost) northing
            x0, y0 = src.xy(0, 0)
            assert (x0, y0) == (pytest.approx(e[0], abs=1e-6), pytest.approx(n[-1], abs=1e-6))
            assert (t.c, t.f) == (pytest.approx(e[0] - dx / 2), pytest.approx(n[-1] + dy / 2))
            band = src.read(1, masked=True)
            expect = ds[v].values[::-1]
            valid = (mask & np.isfinite(ds[v].values))[::-1]
            assert int(np.ma.count_masked(band)) == int((~valid).sum()) > 0
            np.testing.assert_array_equal(band.filled(np.nan)[valid], expect[valid])
            assert src.tags()["units"] == ds[v].attrs["units"] and src.descriptions == (v,)
    with rasterio.open(out / "F_nT.tif") as src:  # the plane at every pixel centre: geotransform right
        a = src.read(1, masked=True)
        rows, cols = np.nonzero(~np.ma.getmaskarray(a))
        xs, ys = rasterio.transform.xy(src.transform, rows, cols)
        np.testing.assert_allclose(a[rows, cols].data, plane(xs, ys), atol=1e-6)


def test_geotiff_variables_option_and_map_nc_path(map_dir, tmp_path, capsys):
    out = tmp_path / "two"
    code, io = run_cli(["export", map_dir / "map.nc", "--geotiff", out, "--variables", "D_deg,F_nT"], capsys)
    assert code == 0, io.err
    assert sorted(p.name for p in out.glob("*.tif")) == ["D_deg.tif", "F_nT.tif"]
    assert "EPSG:32652" in io.out


def test_cli_variables_agree_with_the_library():
    from asvsim.commands.export import GEOTIFF_VARIABLES as CLI
    from asvsim.data.geotiff import GEOTIFF_VARIABLES

    assert CLI == GEOTIFF_VARIABLES


# -- Geosoft XYZ -------------------------------------------------------------------------------------
def parse_xyz(text: str):
    """Header comments ('/'), channel names from the last comment, Line/Tie blocks of rows."""
    header, blocks = [], []
    for line in text.splitlines():
        if line.startswith("/"):
            assert not blocks, "comments only before the first block"
            header.append(line)
            continue
        parts = line.split()
        if len(parts) == 2 and parts[0] in ("Line", "Tie"):
            blocks.append((parts[0], int(parts[1]), []))
            continue
        blocks[-1][2].append([np.nan if p == "*" else float(p) for p in parts])
    names = header[-1][1:].split()
    return header, names, [(k, num, np.array(rows, float)) for k, num, rows in blocks]


def write_csv(path: Path, columns: dict) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(list(columns))
        for row in zip(*columns.values(), strict=True):
            w.writerow(["" if np.isnan(v) else repr(float(v)) for v in row])


def calibrated_columns(positions: str = "latlon") -> dict:
    rng = np.random.default_rng(3)
    k = 40
    line_id = np.r_[np.full(10, 1), np.full(5, -1), np.full(10, 2), np.full(5, -1), np.full(10, 100)]
    cols = {
        "time_s": np.arange(k) * 0.5,
        "lat_deg": 35.3584 + 1e-5 * np.arange(k),
        "lon_deg": 126.8216 + 2e-6 * np.arange(k),
        "mag_x_nT": rng.normal(30000, 500, k),
        "mag_y_nT": rng.normal(-4000, 500, k),
        "mag_z_nT": rng.normal(39000, 500, k),
        "F_nT": rng.normal(50000, 5, k),
        "diurnal_nT": rng.normal(0, 3, k),
        "F_levelled_nT": rng.normal(50000, 5, k),
        "anomaly_nT": rng.normal(0, 5, k),
        "line_id": line_id.astype(float),
        "is_tie": (line_id == 100).astype(float),
    }
    cols["anomaly_nT"][3] = np.nan
    if positions == "en":
        cols["easting_m"] = 337000.0 + np.arange(k)
        cols["northing_m"] = 3914000.0 + 2 * np.arange(k)
        del cols["lat_deg"], cols["lon_deg"]
    return cols


def test_xyz_lines_ties_channels_and_dummies(tmp_path, capsys):
    from pyproj import Transformer

    cols = calibrated_columns()
    write_csv(tmp_path / "calibrated.csv", cols)
    out = tmp_path / "F.xyz"
    code, io = run_cli(["export", tmp_path / "calibrated.csv", "--xyz", out], capsys)
    assert code == 0, io.err
    header, names, blocks = parse_xyz(out.read_text())
    assert names == ["fid", "time_s", "easting_m", "northing_m", "F_raw_nT", "F_nodiurnal_nT", "diurnal_nT",
                     "F_nT", "F_levelled_nT", "anomaly_nT"]  # fmt: skip
    assert [(k, n) for k, n, _ in blocks] == [("Line", 1), ("Line", 2), ("Tie", 100)]
    assert any("10 samples off the survey lines" in h for h in header)
    assert any("EPSG:32652" in h for h in header)
    rows = np.vstack([b for _, _, b in blocks])
    fid = rows[:, 0].astype(int)
    np.testing.assert_array_equal(fid, np.flatnonzero(cols["line_id"] >= 0))
    got = dict(zip(names, rows.T, strict=True))
    to_utm = Transformer.from_crs("EPSG:4326", "EPSG:32652", always_xy=True)
    e, n = to_utm.transform(cols["lon_deg"][fid], cols["lat_deg"][fid])
    np.testing.assert_allclose(got["easting_m"], e, atol=5e-4)
    np.testing.assert_allclose(got["northing_m"], n, atol=5e-4)
    raw = np.sqrt(cols["mag_x_nT"] ** 2 + cols["mag_y_nT"] ** 2 + cols["mag_z_nT"] ** 2)[fid]
    np.testing.assert_allclose(got["F_raw_nT"], raw, atol=5e-4)
    np.testing.assert_allclose(got["F_nodiurnal_nT"], (cols["F_nT"] + cols["diurnal_nT"])[fid], atol=5e-4)
    for c in ("time_s", "diurnal_nT", "F_nT", "F_levelled_nT"):
        np.testing.assert_allclose(got[c], cols[c][fid], atol=5e-4)
    an = got["anomaly_nT"]
    assert np.isnan(an[3]) and np.isnan(an).sum() == 1
    np.testing.assert_allclose(an[~np.isnan(an)], cols["anomaly_nT"][fid][~np.isnan(an)], atol=5e-4)


def test_xyz_without_line_id_is_one_line_and_keeps_the_logs_coordinates(tmp_path, capsys):
    cols = calibrated_columns("en")
    for c in ("line_id", "is_tie", "diurnal_nT", "F_levelled_nT", "anomaly_nT"):
        del cols[c]
    write_csv(tmp_path / "c.csv", cols)
    code, io = run_cli(["export", tmp_path / "c.csv", "--xyz", tmp_path / "o.xyz"], capsys)
    assert code == 0, io.err
    _, names, blocks = parse_xyz((tmp_path / "o.xyz").read_text())
    assert names == ["fid", "time_s", "easting_m", "northing_m", "F_raw_nT", "F_nT"]
    assert [(k, n, len(b)) for k, n, b in blocks] == [("Line", 1, 40)]
    np.testing.assert_allclose(blocks[0][2][:, 2], cols["easting_m"], atol=5e-4)
    np.testing.assert_allclose(blocks[0][2][:, 3], cols["northing_m"], atol=5e-4)


def test_bad_exports_exit_2_one_line_nothing_written(map_dir, tmp_path, capsys, monkeypatch):
    cols = calibrated_columns()
    write_csv(tmp_path / "ok.csv", cols)
    nopos = {k: v for k, v in cols.items() if k not in ("lat_deg", "lon_deg")}
    write_csv(tmp_path / "nopos.csv", nopos)
    frac = dict(cols, line_id=cols["line_id"] + 0.5)
    write_csv(tmp_path / "frac.csv", frac)
    (tmp_path / "exists.xyz").write_text("x")
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "a.txt").write_text("a")
    (tmp_path / "nomap").mkdir()
    uneven = read_grid(map_dir / "map.nc")
    e = uneven["easting_m"].values.copy()
    e[-1] += 1.0
    write_map(uneven.assign_coords(easting_m=e), tmp_path / "uneven.nc")
    cases = [
        (["--xyz", "nopos.csv", "o.xyz"], "no positions"),
        (["--xyz", "frac.csv", "o.xyz"], "frac.csv: column line_id, row 2: 1.5 is not a line number"),
        (["--xyz", "ok.csv", "exists.xyz"], "exists; use --force"),
        (["--xyz", "missing.csv", "o.xyz"], "no such file"),
        (["--xyz", "nomap", "o.xyz"], "is a folder"),
        (["--geotiff", "nomap", "t"], "holds no map.nc"),
        (["--geotiff", "missing", "t"], "no such map folder or file"),
        (["--geotiff", str(map_dir), "foreign"], "not written by asvsim"),
        (["--geotiff", str(map_dir), "t", "--variables", "F_nT,bogus"], "--variables"),
        (["--geotiff", "uneven.nc", "t"], "uneven.nc: easting_m is not evenly spaced"),
        (["--geotiff", "ok.csv", "t"], "cannot read as netCDF"),
        (["--geotiff", str(map_dir), "exists.xyz"], "exists and is a file, not a folder"),
        (["--geotiff", str(map_dir), "exists.xyz/sub"], "is a file, not a folder"),
        (["--geotiff", str(map_dir), "."], "is the current folder"),
        (["--geotiff", str(map_dir), str(map_dir), "--force"], "holds the input"),
        (["--xyz", "ok.csv", ""], "empty path"),
        (["--xyz", "ok.csv", "foreign"], "is a folder; give a file name"),
        (["--xyz", "ok.csv", "ok.csv", "--force"], "is the input"),
    ]
    monkeypatch.chdir(tmp_path)
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    for (opt, src, dst, *extra), needle in cases:
        code, io = run_cli(["export", src, opt, dst, *extra], capsys)
        lines = io.err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and lines[0].startswith("asvsim export: error: "), (src, io.err)
        assert needle in lines[0], (needle, lines[0])
    assert sorted(str(p) for p in tmp_path.rglob("*")) == before
    assert (tmp_path / "exists.xyz").read_text() == "x"
