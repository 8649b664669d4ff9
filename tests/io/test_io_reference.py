"""Reference trajectories: RTKLIB .pos (llh / xyz, calendar / week+sow, GPST / UTC) and CSV.

The small files in tests/io/data are written by :func:`make_files` below (run
``python tests/io/test_io_reference.py`` to regenerate); a test checks that the
stored copies equal what the generator writes.
"""
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import DEG
from deepnav.earth import dcm_en_ned, geodetic_to_ecef
from deepnav.io.errors import InputError
from deepnav.io.reference import ReferenceLayout, read_reference_csv, read_rtklib_pos

DATA = Path(__file__).parent / "data"

_HEAD = """% program   : RTKPOST ver.2.4.2 (format as written by RTKLIB; values made up by deepnav's tests)
% inp file  : rover.obs
% obs start : 2010/07/01 00:00:00.0 GPST (week1590 345600.0s)
% pos mode  : single
%
% (lat/lon/height=WGS84/ellipsoidal,Q=1:fix,2:float,3:sbas,4:dgps,5:single,6:ppp,ns=# of satellites)
"""
LLH_COLS = ("latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)  sdne(m)  "
            "sdeu(m)  sdun(m) age(s)  ratio")
XYZ_COLS = ("x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   sdx(m)   sdy(m)   sdz(m)  sdxy(m)  "
            "sdyz(m)  sdzx(m) age(s)  ratio")


def truth(n=5):
    """Epochs 1 s apart from 2010-07-01 00:00:00 GPST (week 1590, sow 345600), moving north-east."""
    k = np.arange(n)
    lat = (35.0 + 1e-5 * k) * DEG
    lon = (139.0 + 2e-5 * k) * DEG
    h = 50.0 + 0.5 * k
    return k, lat, lon, h


def pos_text(kind="llh", timefmt="cal", tsys="GPST", vel=False, n=5):
    k, lat, lon, h = truth(n)
    cols = LLH_COLS if kind == "llh" else XYZ_COLS
    if vel:
        cols += "  vn(m/s)  ve(m/s)  vu(m/s)"
    lines = [_HEAD + f"%  {tsys:<22s}{cols}"]
    r = geodetic_to_ecef(lat, lon, h)
    for i in k:
        if timefmt == "cal":
            tt = f"2010/07/01 00:00:{i:02d}.000" if tsys == "GPST" else f"2010/06/30 23:59:{45 + i:02d}.000"
        else:
            tt = f"1590 {345600 + i:.3f}"
        if kind == "llh":
            p = f"{lat[i] / DEG:14.9f} {lon[i] / DEG:14.9f} {h[i]:10.4f}"
        else:
            p = f"{r[i, 0]:14.4f} {r[i, 1]:14.4f} {r[i, 2]:14.4f}"
        row = f"{tt} {p}   5   {8 + i % 2}   1.2000   1.1000   2.5000   0.1000  -0.2000   0.3000   0.00    0.0"
        if vel:
            row += f"  {1.0 + i:8.4f} {2.0:8.4f} {-0.5:8.4f}"
        lines.append(row)
    return "\n".join(lines) + "\n"


def csv_text(n=5):
    k, lat, lon, h = truth(n)
    rows = ["# reference written by deepnav tests", "time[s],lat[deg],lon[deg],h[m],vn,ve,vd,roll,pitch,yaw"]
    for i in k:
        rows.append(f"{10.0 + 0.1 * i:.1f},{lat[i] / DEG:.10f},{lon[i] / DEG:.10f},{h[i]:.4f},"
                    f"1.0,2.0,-0.5,{0.1 * i:.2f},-1.0,{350.0 + i:.1f}")
    return "\n".join(rows) + "\n"


FILES = {
    "llh_cal_gpst.pos": lambda: pos_text("llh", "cal"),
    "xyz_weeksow_gpst.pos": lambda: pos_text("xyz", "wk"),
    "llh_cal_utc_vel.pos": lambda: pos_text("llh", "cal", "UTC", vel=True),
    "pva.csv": csv_text,
}


def make_files(folder: Path):
    folder.mkdir(parents=True, exist_ok=True)
    for name, fn in FILES.items():
        (folder / name).write_text(fn())


def test_stored_files_match_generator():
    for name, fn in FILES.items():
        assert (DATA / name).read_text() == fn(), f"regenerate {name}: python {__file__}"


@pytest.mark.parametrize("name", ["llh_cal_gpst.pos", "xyz_weeksow_gpst.pos", "llh_cal_utc_vel.pos"])
def test_rtklib_variants_agree(name):
    ref = read_rtklib_pos(DATA / name)
    k, lat, lon, h = truth()
    assert ref.week0 == 1590 and ref.time_scale == "gps_sow"
    np.testing.assert_allclose(ref.t, 345600.0 + k, atol=1e-9)
    np.testing.assert_allclose(ref.lat, lat, atol=2e-11)   # 9 decimals of a degree ~ 0.1 mm
    np.testing.assert_allclose(ref.lon, lon, atol=2e-11)
    np.testing.assert_allclose(ref.h, h, atol=2e-4)
    np.testing.assert_allclose(ref.r_e, geodetic_to_ecef(lat, lon, h), atol=2e-3)
    np.testing.assert_array_equal(ref.extra["ns"], 8 + k % 2)
    assert ref.extra["Q"][0] == 5 and "sdn" in ref.extra or "sdx" in ref.extra
    if "vel" in name:
        np.testing.assert_allclose(ref.v_n, np.column_stack([1.0 + k, np.full(5, 2.0), np.full(5, 0.5)]))
    else:
        assert not ref.has_velocity


def test_rtklib_week_rollover(tmp_path):
    text = pos_text("llh", "wk").replace("1590 345603.000", "1591 0.000").replace("1590 345604.000", "1591 1.000")
    p = tmp_path / "roll.pos"
    p.write_text(text)
    ref = read_rtklib_pos(p)
    assert ref.week0 == 1590 and ref.t[3] == 604800.0 and ref.t[4] == 604801.0


def test_csv_reference():
    lay = ReferenceLayout(vel=("vn", "ve", "vd"), att=("roll", "pitch", "yaw"))
    ref = read_reference_csv(DATA / "pva.csv", lay)
    k, lat, lon, h = truth()
    np.testing.assert_allclose(ref.t, 10.0 + 0.1 * k)
    np.testing.assert_allclose(ref.lat, lat, atol=1e-12)
    np.testing.assert_allclose(ref.v_n[2], [1.0, 2.0, -0.5])
    np.testing.assert_allclose(ref.rpy[3], np.array([0.3, -1.0, 353.0]) * DEG)


def test_csv_ecef_with_enu_velocity(tmp_path):
    k, lat, lon, h = truth()
    r = geodetic_to_ecef(lat, lon, h)
    v_ned = np.array([3.0, -4.0, 1.0])
    v_e = dcm_en_ned(lat[0], lon[0]) @ v_ned
    p = tmp_path / "e.csv"
    p.write_text("t x y z vx vy vz\n" + "".join(
        f"{i} {r[i, 0] / 1e3:.9f} {r[i, 1] / 1e3:.9f} {r[i, 2] / 1e3:.9f} {v_e[0]} {v_e[1]} {v_e[2]}\n" for i in k))
    lay = ReferenceLayout(time="t", pos=("x", "y", "z"), position="ecef", length_unit="km",
                          vel=("vx", "vy", "vz"), vel_frame="ecef", delimiter=None)
    ref = read_reference_csv(p, lay)
    np.testing.assert_allclose(ref.lat, lat, atol=1e-11)
    np.testing.assert_allclose(ref.h, h, atol=1e-5)
    np.testing.assert_allclose(ref.v_n[0], v_ned, atol=1e-12)


# ---------------------------------------------------------------- reliability
def _check(e, file, line, field):
    assert (e.file, e.line, e.field) == (file, line, field), str(e)
    s = str(e)
    assert "\n" not in s and file in s and f"line {line}" in s and f"'{field}'" in s


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_pos_truncated(tmp_path):
    text = pos_text()
    p = _write(tmp_path, "t.pos", text[: len(text) - 60])
    with pytest.raises(InputError) as ei:
        read_rtklib_pos(p)
    _check(ei.value, "t.pos", 12, "sde")
    with pytest.raises(InputError) as ei:
        read_rtklib_pos(_write(tmp_path, "t.pos", _HEAD + "%  GPST  " + LLH_COLS + "\n"))
    _check(ei.value, "t.pos", 8, "latitude")


def test_pos_wrong_column_count_and_text(tmp_path):
    lines = pos_text().splitlines()
    lines[9] = lines[9].rsplit(" ", 3)[0]
    with pytest.raises(InputError) as ei:
        read_rtklib_pos(_write(tmp_path, "c.pos", "\n".join(lines) + "\n"))
    _check(ei.value, "c.pos", 10, "ratio")
    lines = pos_text().splitlines()
    lines[10] = lines[10].replace(" 51.5000", " 51.5x00")
    with pytest.raises(InputError) as ei:
        read_rtklib_pos(_write(tmp_path, "c.pos", "\n".join(lines) + "\n"))
    _check(ei.value, "c.pos", 11, "height")
    lines = pos_text().splitlines()
    lines[8] = lines[8].replace("00:00:01.000", "00:0a:01.000")
    with pytest.raises(InputError) as ei:
        read_rtklib_pos(_write(tmp_path, "c.pos", "\n".join(lines) + "\n"))
    _check(ei.value, "c.pos", 9, "GPST")


def test_pos_wrong_unit(tmp_path):
    text = pos_text().replace("latitude(deg)", "latitude(rad)")
    with pytest.raises(InputError) as ei:
        read_rtklib_pos(_write(tmp_path, "u.pos", text))
    _check(ei.value, "u.pos", 7, "latitude")
    text = pos_text().replace("latitude(deg) longitude(deg)  height(m)", "e-baseline(m) n-baseline(m) u-baseline(m)")
    with pytest.raises(InputError) as ei:
        read_rtklib_pos(_write(tmp_path, "u.pos", text))
    _check(ei.value, "u.pos", 7, "e-baseline")


def test_csv_truncated_count_text_unit(tmp_path):
    lay = ReferenceLayout(vel=("vn", "ve", "vd"), att=("roll", "pitch", "yaw"))
    text = csv_text()
    with pytest.raises(InputError) as ei:
        read_reference_csv(_write(tmp_path, "r.csv", text[: len(text) - 12]), lay)
    _check(ei.value, "r.csv", 7, "pitch")
    lines = text.splitlines()
    lines[3] += ",9"
    with pytest.raises(InputError) as ei:
        read_reference_csv(_write(tmp_path, "r.csv", "\n".join(lines)), lay)
    _check(ei.value, "r.csv", 4, "#11")
    lines = text.splitlines()
    lines[4] = lines[4].replace(",1.0,2.0,", ",1.0,fast,")
    with pytest.raises(InputError) as ei:
        read_reference_csv(_write(tmp_path, "r.csv", "\n".join(lines)), lay)
    _check(ei.value, "r.csv", 5, "v2")
    with pytest.raises(InputError) as ei:
        read_reference_csv(_write(tmp_path, "r.csv", text.replace("lat[deg]", "lat[grad]")), lay)
    _check(ei.value, "r.csv", 2, "lat")
    with pytest.raises(InputError) as ei:
        read_reference_csv(_write(tmp_path, "r.csv", text), ReferenceLayout(angle_unit="rad"))
    _check(ei.value, "r.csv", 2, "lat")
    with pytest.raises(InputError) as ei:
        ReferenceLayout(angle_unit="gon")
    assert ei.value.field == "angle_unit"


if __name__ == "__main__":
    make_files(DATA)
    print(f"wrote {', '.join(FILES)} in {DATA}")
