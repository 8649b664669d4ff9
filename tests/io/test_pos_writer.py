"""RTKLIB .pos writer: round trip through read_rtklib_pos (positions, time, ENU
sigmas from an ECEF covariance, velocity north/east/up), the column layout of a
real RTKLIB demo5 file, the xyz form, and the sign of the cross terms."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from deepnav.earth import dcm_en_enu, ecef_to_geodetic, geodetic_to_ecef
from deepnav.io.pos_writer import Q_SINGLE, write_pos
from deepnav.io.reference import read_rtklib_pos

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
RTK_POS = DATA / "drive-0708" / "gnss_1934_sf.pos"


def _case(n=50, seed=1):
    rng = np.random.default_rng(seed)
    lat, lon, h = np.deg2rad(40.0966), np.deg2rad(-105.1474), 1601.47
    r0 = geodetic_to_ecef(lat, lon, h)
    r = r0 + rng.normal(size=(n, 3)) * 3.0
    C = dcm_en_enu(lat, lon)
    # ENU covariance with distinct sigmas and correlations, rotated to ECEF
    L = np.array([[1.0, 0, 0], [0.3, 2.0, 0], [-0.5, 0.4, 3.0]])
    P_enu = L @ L.T
    P_e = C @ P_enu @ C.T
    v_enu = np.array([1.5, -2.0, 0.25])
    v = np.tile(C @ v_enu, (n, 1))
    return r, np.tile(P_e, (n, 1, 1)), P_enu, v, v_enu


def test_round_trip_llh_with_velocity(tmp_path):
    r, P, P_enu, v, v_enu = _case()
    sow = 243258.499 + 0.25 * np.arange(len(r))
    r[7] = np.nan                                       # an epoch without solution: no line
    p = tmp_path / "a.pos"
    n = write_pos(p, 2374, sow, r, q=Q_SINGLE, ns=np.arange(len(r)) % 20 + 4, cov_e=P, v_e=v,
                  cov_v=P * 1e-4, header_lines=["pos mode  : single"])
    assert n == len(r) - 1
    ref = read_rtklib_pos(p)
    keep = np.isfinite(r[:, 0])
    assert ref.week0 == 2374
    np.testing.assert_allclose(ref.t, sow[keep], atol=5e-4)
    # 1e-9 deg ~ 0.1 mm horizontally, 0.1 mm in height
    np.testing.assert_allclose(ref.r_e, r[keep], atol=5e-4)
    np.testing.assert_allclose(ref.extra["Q"], 5)
    np.testing.assert_allclose(ref.extra["ns"], (np.arange(len(r)) % 20 + 4)[keep])
    np.testing.assert_allclose(ref.extra["sdn"], np.sqrt(P_enu[1, 1]), atol=1e-4)
    np.testing.assert_allclose(ref.extra["sde"], np.sqrt(P_enu[0, 0]), atol=1e-4)
    np.testing.assert_allclose(ref.extra["sdu"], np.sqrt(P_enu[2, 2]), atol=1e-4)
    for key, (a, b) in {"sdne": (1, 0), "sdeu": (0, 2), "sdun": (2, 1)}.items():
        exp = np.sign(P_enu[a, b]) * np.sqrt(abs(P_enu[a, b]))
        np.testing.assert_allclose(ref.extra[key], exp, atol=1e-4)
    assert ref.extra["sdeu"][0] < 0                     # negative correlation keeps its sign
    # velocity: the reader returns NED, the file holds north, east, UP
    np.testing.assert_allclose(ref.v_n[:, 0], v_enu[1], atol=1e-5)
    np.testing.assert_allclose(ref.v_n[:, 1], v_enu[0], atol=1e-5)
    np.testing.assert_allclose(ref.v_n[:, 2], -v_enu[2], atol=1e-5)
    np.testing.assert_allclose(ref.extra["sdvu"], 0.01 * np.sqrt(P_enu[2, 2]), atol=1e-5)
    txt = p.read_text().splitlines()
    assert txt[0].startswith("% program   : deepnav") and txt[1] == "% pos mode  : single"


def test_layout_matches_rtklib_demo5_file(tmp_path):
    if not RTK_POS.exists():
        pytest.skip(f"shared real data not available: {RTK_POS}")
    lines = RTK_POS.read_text().splitlines()
    rh = next(ln for ln in lines if ln.startswith("%  GPST"))
    row = next(ln for ln in lines if not ln.startswith("%"))
    toks = row.split()
    lat, lon, h = float(toks[2]), float(toks[3]), float(toks[4])
    r = geodetic_to_ecef(np.deg2rad(lat), np.deg2rad(lon), h)[None]
    d = row.split()[0] + " " + row.split()[1]
    y, mo, dd = map(int, d[:10].split("/"))
    import datetime as dt
    t = dt.datetime(y, mo, dd, int(d[11:13]), int(d[14:16])) - dt.datetime(1980, 1, 6)
    sec = t.total_seconds() + float(d[17:])
    p = tmp_path / "b.pos"
    write_pos(p, 0, np.array([sec]), r, q=1, ns=21, v_e=np.zeros((1, 3)))
    mine = p.read_text().splitlines()
    mh = next(ln for ln in mine if ln.startswith("%  GPST"))
    mrow = mine[-1]
    assert mh.split() == rh.split()                     # same column names and units
    # 2 time tokens + 22 values (the shared file was rewritten with %.7f everywhere;
    # ours keeps RTKLIB's C formats, e.g. %14.9f for latitude)
    assert len(mrow.split()) == len(toks) == 24
    mt = mrow.split()
    assert mt[:2] == toks[:2]                           # same time text
    assert abs(float(mt[2]) - lat) < 1e-9 and len(mt[2].split(".")[1]) == 9
    assert abs(float(mt[4]) - h) < 1e-4
    assert mt[5:7] == ["1", "21"]
    # the reader reads both files the same way
    a, b = read_rtklib_pos(RTK_POS), read_rtklib_pos(p)
    assert list(a.extra) == list(b.extra)
    np.testing.assert_allclose(b.r_e[0], a.r_e[0], atol=1e-3)


def test_xyz_form_round_trip_and_sigmas(tmp_path):
    r, P, _, v, _ = _case(5)
    p = tmp_path / "c.pos"
    write_pos(p, 2000, 100.0 + np.arange(5), r, q=5, ns=8, cov_e=P, form="xyz")
    ref = read_rtklib_pos(p)
    np.testing.assert_allclose(ref.r_e, r, atol=1e-4)
    np.testing.assert_allclose(ref.extra["sdx"], np.sqrt(P[:, 0, 0]), atol=1e-4)
    np.testing.assert_allclose(ref.extra["sdzx"], np.sign(P[:, 2, 0]) * np.sqrt(np.abs(P[:, 2, 0])),
                               atol=1e-4)


def test_time_rounding_and_week_rollover(tmp_path):
    lat, lon = np.deg2rad(35.0), np.deg2rad(139.0)
    r = np.tile(geodetic_to_ecef(lat, lon, 50.0), (2, 1))
    p = tmp_path / "d.pos"
    write_pos(p, 1590, np.array([604799.9996, 604800.5]), r, q=5, ns=6)
    rows = [ln for ln in p.read_text().splitlines() if not ln.startswith("%")]
    assert rows[0].startswith("2010/07/04 00:00:00.000")   # rounded, never ":60.000"
    assert rows[1].startswith("2010/07/04 00:00:00.500")
    ref = read_rtklib_pos(p)
    assert ref.week0 == 1591
    np.testing.assert_allclose(ref.t, [0.0, 0.5], atol=1e-6)
    assert ecef_to_geodetic(ref.r_e[0])[2] == pytest.approx(50.0, abs=1e-4)


def test_vectorized_rows_equal_python_formatting():
    """The data lines built by NumPy (``_rows``/``_fixed``) are, character for character,
    ``fmt % (time, *row)`` as the writer formatted them before. Each row has values that
    fit their fields (magnitudes 1e-9 .. field width), every other row one special value: an exact
    half of the last digit or one ulp either side of it (ties go to even), a dyadic
    value, -0.0 or a tiny negative ('-0.0000'), NaN, inf, or one too wide for its field
    (Python widens it); integers negative and of three or four digits."""
    from deepnav.io.pos_writer import _fixed, _rows
    rng = np.random.default_rng(22)
    fields = [(14, 9), (14, 9), (10, 4), (3, None), (3, None)] + [(8, 4)] * 6 + [(6, 2), (6, 1)] \
        + [(10, 5)] * 3 + [(9, 5)] + [(8, 5)] * 5 + [(14, 4)]
    fmt = "%s" + "".join(f" %{w}d" if d is None else f" %{w}.{d}f" for w, d in fields)
    n, m = 60_000, len(fields)
    v = np.empty((n, m))
    for j, (w, d) in enumerate(fields):
        if d is None:
            v[:, j] = rng.integers(-99, 1000, n)
        else:
            top = 10.0 ** (w - d - 2)                    # fits with a sign
            v[:, j] = rng.uniform(-1, 1, n) * top * 10.0 ** -rng.integers(0, 9, n)
    col = rng.integers(0, m, n)
    kind = rng.integers(0, 9, n)
    for i in range(0, n, 2):                             # every other row: one special value
        w, d = fields[col[i]]
        if d is None:
            v[i, col[i]] = rng.integers(-1000, 10000)
            continue
        k = rng.integers(-10 ** 6, 10 ** 6)
        half = (k + 0.5) / 10.0 ** d
        v[i, col[i]] = [half, np.nextafter(half, np.inf), np.nextafter(half, -np.inf),
                        k * 0.5 ** rng.integers(1, 12), -0.0, -10.0 ** -(d + 2), np.nan,
                        np.inf * rng.choice([-1, 1]), 10.0 ** (w - d) * rng.uniform(1, 1e3)][kind[i]]
    ts = [f"2010/07/01 {h:02d}:{mi:02d}:{s:06.3f}" for h, mi, s in
          zip(rng.integers(0, 24, n), rng.integers(0, 60, n), rng.uniform(0, 59.999, n))]
    got = _rows(ts, fields, fmt, v)
    want = [fmt % (t, *[int(x) if d is None else x for x, (w, d) in zip(row, fields)])
            for t, row in zip(ts, v.tolist())]
    bad = [i for i in range(n) if got[i] != want[i]]
    assert not bad, (len(bad), got[bad[0]], want[bad[0]])
    # most rows, and most special values, went through NumPy, not the fallback
    slow = np.zeros(n, bool)
    for j, (w, d) in enumerate(fields):
        slow |= _fixed(v[:, j], w, d)[1]
    assert 0.2 < slow.mean() < 0.6
