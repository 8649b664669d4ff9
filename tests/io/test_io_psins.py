"""PSINS readers: synthetic files (format, scale, axes, time), the real files, bad input."""
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from deepnav.attitude import dcm_nb_from_euler
from deepnav.constants import ARCSEC, C_LIGHT, DEG, F_L1
from deepnav.earth import normal_gravity
from deepnav.io.errors import InputError
from deepnav.io.psins import EPHS_COLUMNS, psins_att_to_dcm_nb, read_psins_imu, read_psins_tc_mat

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
LASER = DATA / "psins-lasergyro-static" / "lasergyro.imu"
TC = DATA / "psins-vehicle" / "insgpseo_tc.mat"
need_laser = pytest.mark.skipif(not LASER.exists(), reason=f"real data absent: {LASER}")
need_tc = pytest.mark.skipif(not TC.exists(), reason=f"real data absent: {TC}")

HEAD = ("% PSINS-format SIMU log file written by the test\n% comment\n\n"
        "1.0 -2.0 -90.600000 0.0 0.0 0.0\n"
        "34.24604800 108.90966400 380.000 5.0 10.0 9.780327\n"
        "0.1 0.2 0.3 125.0 100.0 50.0\n")


def counts(n=50, seed=1, ncol=6):
    rng = np.random.default_rng(seed)
    c = rng.integers(-9, 10, size=(n, ncol))
    c[:, 5] += 80
    return c


def write(tmp_path, c, head=HEAD, name="lg.imu"):
    p = tmp_path / name
    p.write_text(head + "".join(" ".join(str(v) for v in r) + "\n" for r in c))
    return p


def test_synthetic_scale_axes_time(tmp_path):
    c = counts()
    p = write(tmp_path, c)
    log, h = read_psins_imu(p)  # FRD
    assert len(log) == 50 and log.body == "frd" and log.quality.ok
    np.testing.assert_allclose(log.t, 5.0 + 0.01 * np.arange(1, 51))
    g_rfu = c[:, :3] * np.array([0.1, 0.2, 0.3]) * ARCSEC
    a_rfu = c[:, 3:6] * np.array([125.0, 100.0, 50.0]) * 1e-6 * 9.780327
    np.testing.assert_allclose(log.dtheta_b, np.column_stack([g_rfu[:, 1], g_rfu[:, 0], -g_rfu[:, 2]]))
    np.testing.assert_allclose(log.dv_b, np.column_stack([a_rfu[:, 1], a_rfu[:, 0], -a_rfu[:, 2]]))
    raw, _ = read_psins_imu(p, body="rfu")
    np.testing.assert_allclose(raw.dtheta_b, g_rfu)
    assert h.lat == pytest.approx(34.246048 * DEG) and h.dt == 0.01 and h.t0 == 5.0
    assert h.att0_psins == pytest.approx((1.0 * DEG, -2.0 * DEG, -90.6 * DEG))
    assert not h.has_timing


def test_attitude_mapping_psins_to_ned():
    # level, PSINS yaw -90.6 (counter-clockwise positive) = NED heading +90.6
    C = psins_att_to_dcm_nb(0.0, 0.0, -90.6 * DEG)
    np.testing.assert_allclose(C, dcm_nb_from_euler(0.0, 0.0, 90.6 * DEG), atol=1e-15)
    # small pitch (about right axis) and roll (about forward axis) keep their sign
    C = psins_att_to_dcm_nb(0.01, 0.02, 0.0)
    from deepnav.attitude import euler_from_dcm_nb
    r, p, y = euler_from_dcm_nb(C)
    assert r == pytest.approx(0.02, abs=1e-4) and p == pytest.approx(0.01, abs=1e-4)
    # PSINS body y (forward) in ENU = column 1 of C_enu,rfu; ours: body x in NED
    C = psins_att_to_dcm_nb(0.0, 0.0, 30 * DEG)   # PSINS: yaw 30 deg = 30 deg west of north
    np.testing.assert_allclose(C[:, 0], [np.cos(30 * DEG), -np.sin(30 * DEG), 0.0], atol=1e-15)


def test_timing_column(tmp_path):
    c = counts(ncol=7)
    c[:, 6] = np.arange(50) * 3
    log, h = read_psins_imu(write(tmp_path, c))
    assert h.has_timing
    np.testing.assert_allclose(log.t, 5.0 + 0.01 * np.arange(1, 51) + np.arange(50) * 3e-6)


def test_saturation_in_counts(tmp_path):
    c = counts()
    c[20, 0] = 5000
    p = write(tmp_path, c)
    with pytest.raises(InputError) as ei:
        read_psins_imu(p, gyro_saturation=4000)
    assert (ei.value.line, ei.value.field) == (6 + 1 + 20, "gx")  # 6 header/comment/blank lines
    log, _ = read_psins_imu(p, gyro_saturation=4000, on_bad="bridge")
    assert log.quality.flagged[20] and log.quality.issues[0].kind == "saturated"


# ---------------------------------------------------------------- reliability
def _check(e, file, line, field):
    assert (e.file, e.line, e.field) == (file, line, field), str(e)
    s = str(e)
    assert "\n" not in s and file in s and f"line {line}" in s and f"'{field}'" in s


def test_truncated(tmp_path):
    p = write(tmp_path, counts(5))
    text = p.read_text()
    p.write_text(text[: text.rfind(" ", 0, len(text) - 5)])       # cut in the last row
    with pytest.raises(InputError) as ei:
        read_psins_imu(p)
    _check(ei.value, "lg.imu", 11, "ay")
    p.write_text(HEAD.rsplit("\n", 2)[0] + "\n")                    # only 2 header rows
    with pytest.raises(InputError) as ei:
        read_psins_imu(p)
    _check(ei.value, "lg.imu", 6, "gf_x")
    p.write_text(HEAD[: HEAD.index("34.246") + 20])                 # cut inside header row 2
    with pytest.raises(InputError) as ei:
        read_psins_imu(p)
    _check(ei.value, "lg.imu", 5, "h0_m")


def test_wrong_column_count(tmp_path):
    c = [list(r) for r in counts(8)]
    c[4] = c[4][:4]
    with pytest.raises(InputError) as ei:
        read_psins_imu(write(tmp_path, c))
    _check(ei.value, "lg.imu", 11, "ay")
    c = [list(r) for r in counts(8)]
    c[0] = c[0][:5]
    with pytest.raises(InputError) as ei:
        read_psins_imu(write(tmp_path, c))
    _check(ei.value, "lg.imu", 7, "az")


def test_text_in_numeric_field(tmp_path):
    c = [[str(v) for v in r] for r in counts(8)]
    c[2][1] = "x7"
    with pytest.raises(InputError) as ei:
        read_psins_imu(write(tmp_path, c))
    _check(ei.value, "lg.imu", 9, "gy")
    c = [[str(v) for v in r] for r in counts(8)]
    c[3][4] = "1.5"
    with pytest.raises(InputError) as ei:
        read_psins_imu(write(tmp_path, c))
    _check(ei.value, "lg.imu", 10, "ay")
    assert "non-integer" in str(ei.value)
    with pytest.raises(InputError) as ei:
        read_psins_imu(write(tmp_path, counts(3), head=HEAD.replace("380.000", "380m")))
    _check(ei.value, "lg.imu", 5, "h0_m")


def test_wrong_unit_declared(tmp_path):
    # g written in units of g0 instead of m/s^2; sampling interval in s instead of ms (0 ms after cut)
    with pytest.raises(InputError) as ei:
        read_psins_imu(write(tmp_path, counts(3), head=HEAD.replace("9.780327", "1.0")))
    _check(ei.value, "lg.imu", 5, "g")
    with pytest.raises(InputError) as ei:
        read_psins_imu(write(tmp_path, counts(3), head=HEAD.replace(" 10.0 ", " -0.01 ")))
    _check(ei.value, "lg.imu", 5, "dt_ms")
    head = HEAD.replace("0.1 0.2 0.3 125.0", "% a comment between header rows\n0.1 0.2 0.3 -125.0")
    with pytest.raises(InputError) as ei:                       # negative scale, after a comment
        read_psins_imu(write(tmp_path, counts(3), head=head))
    _check(ei.value, "lg.imu", 7, "af_x")
    with pytest.raises(InputError) as ei:
        read_psins_imu(write(tmp_path, counts(3), head=head.replace("9.780327", "1.0")))
    _check(ei.value, "lg.imu", 5, "g")


def _mat(tmp_path, **over):
    rng = np.random.default_rng(0)
    n = 400
    imu = np.zeros((n, 7))
    imu[:, 5] = 9.8 * 0.005
    imu[:, 6] = 0.005 * np.arange(n)
    t = np.repeat(np.arange(1000.0, 1020.0), 2)
    prn = np.tile([3.0, 7.0], 20)
    rr = np.where(prn == 3, 300.0, -500.0)                        # range rates, m/s
    pr = 2.1e7 + rr * (t - 1000.0) + rng.normal(0, 0.3, len(t))
    obss = np.column_stack([t, prn, pr, pr - 1e4, np.full(len(t), 0.05), -rr])
    ephs = np.zeros((32, 31))
    ephs[2, 0], ephs[2, 12], ephs[2, 13] = 3, 5153.6, 187200.0
    d = dict(imu=imu, obss=obss, ephs=ephs, t0=np.array([[185000.0]]))
    d.update(over)
    p = tmp_path / "tc.mat"
    scipy.io.savemat(p, d)
    return p


def test_mat_synthetic_and_bad(tmp_path):
    d = read_psins_tc_mat(_mat(tmp_path))
    assert d.t0 == 185000.0 and d.imu.t[0] == 185000.0
    rate = d.obs.pseudorange_rate_m_s[d.obs.prn == 3]
    np.testing.assert_allclose(rate, 300.0)
    np.testing.assert_allclose(d.obs.doppler_hz, -d.obs.pseudorange_rate_m_s * F_L1 / C_LIGHT)
    assert list(d.eph["prn"]) == [3] and d.eph["sqrt_a"][0] == 5153.6
    # truncated variable (6 columns), missing variable, Doppler in Hz (wrong unit) or with + sign
    p = _mat(tmp_path, imu=np.zeros((10, 6)))
    with pytest.raises(InputError) as ei:
        read_psins_tc_mat(p)
    assert ei.value.field == "imu" and "tc.mat" in str(ei.value)
    m = scipy.io.loadmat(_mat(tmp_path))
    obss = m["obss"].copy()
    obss[:, 5] = obss[:, 5] * F_L1 / C_LIGHT
    with pytest.raises(InputError) as ei:
        read_psins_tc_mat(_mat(tmp_path, obss=obss))
    assert ei.value.field == "obss.doppler" and "looks like Hz" in str(ei.value)
    assert f"line {ei.value.line}" in str(ei.value)
    obss[:, 5] = -m["obss"][:, 5]
    with pytest.raises(InputError) as ei:
        read_psins_tc_mat(_mat(tmp_path, obss=obss))
    assert "opposite sign" in str(ei.value)
    obss = m["obss"].copy()
    obss[7, 2] = np.nan
    with pytest.raises(InputError) as ei:
        read_psins_tc_mat(_mat(tmp_path, obss=obss))
    assert (ei.value.line, ei.value.field) == (8, "obss.C1")
    with pytest.raises(InputError) as ei:                  # text where numbers belong
        read_psins_tc_mat(_mat(tmp_path, imu="abc"))
    assert ei.value.field == "imu"
    p = tmp_path / "not.mat"
    p.write_text("hello")
    with pytest.raises(InputError):
        read_psins_tc_mat(p)


# ---------------------------------------------------------------- real files
@need_laser
def test_real_lasergyro_header_and_gravity():
    log, h = read_psins_imu(LASER)
    assert len(log) == 184718 and log.quality.ok
    assert h.dt == 0.01 and h.g == 9.780327 and not h.has_timing
    assert np.degrees(h.att0_psins[2]) == pytest.approx(-90.6)
    assert np.degrees(h.euler_ned0()[2]) == pytest.approx(90.6)
    assert np.degrees([h.lat, h.lon]) == pytest.approx([34.246048, 108.909664])
    # the micro-g unit uses the header g: |f| = local normal gravity to 1e-4 m/s^2
    f = np.linalg.norm(log.dv_b.sum(0) / log.intervals.sum())
    assert f == pytest.approx(float(normal_gravity(h.lat, h.h)), abs=1e-4)
    assert log.dv_b[:, 2].mean() < 0  # FRD: specific force up = -z


@need_tc
def test_real_tc_mat_columns_and_doppler():
    d = read_psins_tc_mat(TC)
    assert d.t0 == 185492.5 and len(d.imu) == 27280
    assert d.imu.t[0] == 185492.5 and d.imu.rate_hz == 200.0
    assert [i.kind for i in d.imu.quality.issues] == ["gap"] and d.imu.quality.issues[0].count == 2
    e = d.eph
    assert len(EPHS_COLUMNS) == 31 and len(e["prn"]) == 10
    assert np.all(np.abs(e["sqrt_a"] - 5153.6) < 0.3)
    assert np.all((e["e"] > 0) & (e["e"] < 0.03))
    assert np.all(np.abs(e["i0"] - 0.96) < 0.05)
    assert np.all(e["toe"] % 16 == 0) and np.all(e["toc"] == e["toe"])
    assert np.all(e["week"] == 2183)
    assert np.all(np.abs(e["omega_dot"] + 8e-9) < 2e-9)
    assert np.all((np.abs(e["delta_n"]) > 1e-9) & (np.abs(e["delta_n"]) < 1e-8))
    assert np.all(np.abs(e["tgd"]) < 5e-8) and np.all(np.abs(e["af0"]) < 1e-3)
    assert np.all((e["iode"] >= 0) & (e["iode"] <= 255) & (e["iode"] == np.round(e["iode"])))
    for k in ("m0", "omega0", "omega"):
        assert np.all(np.abs(e[k]) <= np.pi + 1e-9)
    # Doppler: pseudorange rate from the reader against consecutive C1 differences
    o = d.obs
    assert len(o) == 10584 and set(np.unique(o.prn)) == {5, 10, 13, 15, 18, 23, 24, 29}
    for prn in (5, 18, 24):
        s = o.prn == prn
        t, pr, rate = o.sow[s], o.pseudorange_m[s], o.pseudorange_rate_m_s[s]
        ok = np.diff(t) == 1.0
        mid = 0.5 * (rate[1:] + rate[:-1])
        assert np.median(np.abs(np.diff(pr)[ok] - mid[ok])) < 0.2
        assert np.median(np.abs(mid[ok])) > 50
    np.testing.assert_allclose(o.pseudorange_rate_m_s, -o.doppler_hz * C_LIGHT / F_L1)


@need_tc
def test_real_tc_mat_axes_are_frd():
    """Default mapping ('-x', 'y', '-z'): in a turn the centripetal acceleration is on
    body y with f_y = v * w_z (FRD: a right turn, w_z > 0, pushes towards +y), v > 0."""
    d = read_psins_tc_mat(TC)
    n = len(d.imu) // 200 * 200
    w = d.imu.dtheta_b[:n].reshape(-1, 200, 3).sum(1)
    f = d.imu.dv_b[:n].reshape(-1, 200, 3).sum(1)
    assert np.corrcoef(f[:, 1], w[:, 2])[0, 1] > 0.8
    assert np.abs(np.corrcoef(f[:, 0], w[:, 2])[0, 1]) < 0.3
    assert 2.0 < np.polyfit(w[:, 2], f[:, 1], 1)[0] < 8.0      # the speed, m/s
    assert f[:, 2].mean() < -9.0                                 # specific force up = -z
    raw = read_psins_tc_mat(TC, axes=("x", "y", "z"), body="raw")
    np.testing.assert_array_equal(raw.imu.dv_b[:, 0], -d.imu.dv_b[:, 0])
