"""Stream-import benchmark (issue 14): one hour of streams into a survey log.

Run: ``.venv/bin/python benchmarks/bench_import.py``. Writes one hour of synthetic streams
(GNSS 10 Hz: 36 000 rows; attitude 100 Hz: 360 000 rows; magnetometer 10 Hz: 36 000 rows; a
turning, rolling boat) as CSVs into a temporary folder, then times, best of ``--repeats``:

* ``import``: :func:`asvsim.calibration.lag.import_streams` from the CSV paths with a given lag
  (read and validate the three files, slerp the attitude, interpolate the positions in the
  local frame, drop gap samples) plus writing the survey-log CSV: target < 2 s;
* ``pandas read``: ``pandas.read_csv`` of the same three files and nothing else (the floor
  any importer that reads these CSVs pays);
* ``estimate lag``: :func:`asvsim.calibration.lag.estimate_mag_lag` on the same streams
  (printed for information; ``--estimate-lag`` adds it to an import).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from asvsim.calibration.lag import estimate_mag_lag, import_streams
from asvsim.commands.import_log import LOG_FORMATS
from asvsim.data import write_table
from asvsim.geo import LocalFrame

#: Target wall time of the one-hour import (issue 14).
IMPORT_TARGET_S = 2.0
DURATION_S = 3600.0
RATES_HZ = {"gnss": 10.0, "attitude": 100.0, "mag": 10.0}
LAG_S = 0.3
LAT0, LON0 = 35.3584, 126.8216


def _best_of(fn, repeats: int) -> tuple[float, object]:
    best, out = math.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def write_streams(folder: Path, seed: int = 0) -> dict[str, Path]:
    """One hour of streams: box turns at 6 deg/s, 3 deg waves, 0.8 m/s, 5 nT noise."""
    rng = np.random.default_rng(seed)
    paths = {}
    ta = np.arange(0.0, DURATION_S, 1.0 / RATES_HZ["attitude"])
    yaw = np.mod(np.cumsum(np.where(np.mod(ta, 75.0) < 15.0, 6.0, 0.0)) / RATES_HZ["attitude"], 360.0)
    roll = 3.0 * np.sin(2 * np.pi * 0.25 * ta)
    pitch = 2.0 * np.sin(2 * np.pi * 0.33 * ta + 1.0)
    paths["attitude"] = folder / "attitude.csv"
    write_table(paths["attitude"], {"time_s": ta, "roll_deg": roll, "pitch_deg": pitch, "yaw_deg": yaw})
    step = int(RATES_HZ["attitude"] / RATES_HZ["gnss"])
    tg = ta[::step]
    yr = np.radians(yaw[::step])
    north = np.cumsum(0.8 * np.cos(yr)) / RATES_HZ["gnss"]
    east = np.cumsum(0.8 * np.sin(yr)) / RATES_HZ["gnss"]
    lat, lon = LocalFrame(LAT0, LON0).to_geodetic(north, east)
    paths["gnss"] = folder / "gnss.csv"
    write_table(paths["gnss"], {"time_s": tg, "lat_deg": lat, "lon_deg": lon})
    step = int(RATES_HZ["attitude"] / RATES_HZ["mag"])
    tm = ta[::step]
    c, s = np.cos(np.radians(yaw[::step])), np.sin(np.radians(yaw[::step]))
    mag = np.column_stack([30000 * c, -30000 * s, 39000 + 0 * c]) + rng.normal(0, 5.0, (len(tm), 3))
    paths["mag"] = folder / "mag.csv"
    write_table(
        paths["mag"],
        {"time_s": tm + LAG_S, "mag_x_nT": mag[:, 0], "mag_y_nT": mag[:, 1], "mag_z_nT": mag[:, 2]},
    )
    return paths


def bench_import(repeats: int = 3) -> dict:
    """Time the import, pandas' read of the same files and the lag estimate."""
    import pandas as pd

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        paths = write_streams(folder)
        rows = {k: sum(1 for _ in open(p)) - 1 for k, p in paths.items()}
        out = folder / "log.csv"

        def run_import():
            res = import_streams(paths["gnss"], paths["attitude"], paths["mag"], mag_lag_s=LAG_S)
            write_table(out, res.log.columns, formats=LOG_FORMATS)  # as asvsim import writes it
            return res

        t_import, res = _best_of(run_import, repeats)
        t_pandas, _ = _best_of(lambda: [pd.read_csv(p) for p in paths.values()], repeats)
        att = pd.read_csv(paths["attitude"]).to_dict("series")
        mag = pd.read_csv(paths["mag"]).to_dict("series")
        t_lag, est = _best_of(lambda: estimate_mag_lag(att, mag), 1)
    return {
        "rows": rows,
        "import_s": t_import,
        "pandas_read_s": t_pandas,
        "estimate_lag_s": t_lag,
        "lag_estimate_s": est.lag_s,
        "kept": res.counts["kept"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    r = bench_import(ap.parse_args().repeats)
    print(
        "one hour of streams: "
        + ", ".join(f"{k} {v} rows" for k, v in r["rows"].items())
        + f"; {r['kept']} log rows"
    )
    verdict = "meets" if r["import_s"] < IMPORT_TARGET_S else "MISSES"
    print(
        f"import (read + validate + resample + write): {r['import_s']:.2f} s "
        f"({verdict} the {IMPORT_TARGET_S:g} s target)"
    )
    print(
        f"pandas.read_csv of the same three files:     {r['pandas_read_s']:.2f} s "
        f"(import / pandas read = {r['import_s'] / r['pandas_read_s']:.1f})"
    )
    print(
        f"estimate lag (for information):              {r['estimate_lag_s']:.2f} s "
        f"(estimate {r['lag_estimate_s']:.3f} s, injected {LAG_S:g} s)"
    )


if __name__ == "__main__":
    main()
