"""Fixed per-axis instrument errors, g-dependent gyro bias, Groves' constellation and
profile format: each against an independent closed form."""
import math
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import DEG, DEG_PER_H, G0, PPM
from deepnav.imu import draw_errors, simulate_imu
from deepnav.imu.grades import IMU_GRADES, ImuSpec
from deepnav.imu.model import apply_errors

MA = np.array([[50000, -15000, 10000], [-7500, -60000, 12500], [-12500, 5000, 20000]]) * PPM
GG = np.array([[90, -110, -60], [-50, 190, -160], [30, 110, -130]]) * DEG_PER_H / G0


def _spec():
    return ImuSpec(accel_bias=0.0, accel_sf=0.0, accel_misalign=0.0, accel_k2=0.0, gyro_drift=0.0,
                   gyro_sf=0.0, gyro_misalign=0.0, fixed_accel_bias=(0.1, -0.2, 0.3),
                   fixed_accel_matrix=tuple(MA.ravel()), fixed_gyro_bias=(1e-4, 2e-4, -3e-4),
                   fixed_gyro_matrix=tuple(MA.T.ravel()), gyro_g_sens=tuple(GG.ravel()))


def test_fixed_values_replace_draws_and_match_groves_model():
    """Groves eq. 4.16-4.18: f~ = b_a + (I + M_a) f, w~ = b_g + (I + M_g) w + G_g f."""
    err = draw_errors(_spec(), np.random.default_rng(1))
    rng = np.random.default_rng(2)
    f, w, T = rng.normal(size=(5, 3)) * 5, rng.normal(size=(5, 3)), 0.01
    dth, dv = apply_errors(err, w * T, f * T, T)
    f_ref = np.array([0.1, -0.2, 0.3]) + f @ (np.eye(3) + MA).T
    w_ref = np.array([1e-4, 2e-4, -3e-4]) + w @ (np.eye(3) + MA.T).T + f @ GG.T
    np.testing.assert_allclose(dv / T, f_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dth / T, w_ref, rtol=0, atol=1e-12)


def test_per_axis_sigma_and_stream_unchanged():
    s = IMU_GRADES["mems"]
    import dataclasses
    pa = dataclasses.replace(s, accel_bias=(s.accel_bias, 2 * s.accel_bias, 0.0))
    a = draw_errors(s, np.random.default_rng(3)).vector
    b = draw_errors(pa, np.random.default_rng(3)).vector
    np.testing.assert_allclose(b[:3], a[:3] * [1, 2, 0])
    np.testing.assert_allclose(b[3:], a[3:])
    with pytest.raises(ValueError, match="accel_bias"):
        dataclasses.replace(s, accel_bias=(1.0, 2.0))
    with pytest.raises(ValueError, match="gyro_g_sens"):
        dataclasses.replace(s, gyro_g_sens=(1.0,) * 4)


def test_quantization_remainder_carried_like_groves():
    """Groves' IMU_model: out = q round((x + r_old/T)/q), r = r_old + (x - out) T."""
    rng = np.random.default_rng(4)
    T, q = 0.01, 0.1
    f = rng.normal(size=(500, 3)) * 0.3 + 9.8
    spec = dataclasses_replace_noiseless(q * T)
    out = simulate_imu(np.arange(500) * T, np.zeros((500, 3)), f * T, T, spec,
                       draw_errors(spec, rng), rng).dv_b / T
    r = np.zeros(3)
    ref = np.empty_like(f)
    for k in range(500):
        ref[k] = q * np.round((f[k] + r / T) / q)
        r = r + (f[k] - ref[k]) * T
    np.testing.assert_allclose(out, ref, atol=1e-9)


def dataclasses_replace_noiseless(accel_quantum):
    return ImuSpec(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, accel_quantum=accel_quantum)


def test_groves_constellation_closed_form():
    from deepnav.gnss.constellation import groves_constellation
    week, sow = 1600, 100000.0
    nav = groves_constellation(week, sow)
    mu, r, we = 3.986004418e14, 2.656175e7, 7.292115e-5
    n = math.sqrt(mu / r ** 3)
    t = np.array([0.0, 37.5, 600.0])
    for j in (1, 6, 17, 30):
        st = nav.sat_state(f"G{j:02d}", week, sow + t)
        u = 2 * math.pi * (j - 1) / 30 + n * t
        Om = math.pi * (j % 6) / 3 - we * t
        ro = np.stack([r * np.cos(u), r * np.sin(u), 0 * u], 1)
        i = 55 * DEG
        x = ro[:, 0] * np.cos(Om) - ro[:, 1] * np.cos(i) * np.sin(Om)
        y = ro[:, 0] * np.sin(Om) + ro[:, 1] * np.cos(i) * np.cos(Om)
        z = ro[:, 1] * np.sin(i)
        np.testing.assert_allclose(st.pos_e, np.stack([x, y, z], 1), atol=1e-3)


DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "groves-profile-1" / "Profile_1.csv"


def test_groves_profile_format():
    if not DATA.exists():
        pytest.skip("shared data groves-profile-1 absent")
    from deepnav.earth import dcm_en_ned, ecef_to_geodetic
    from deepnav.trajectory.from_file import TrajectoryFileError, truth_from_file
    with pytest.raises(TrajectoryFileError, match="missing column"):
        truth_from_file(DATA, rate_hz=100.0)            # headerless: refused as 'columns'
    tr = truth_from_file(DATA, rate_hz=100.0, fmt="groves")
    d = np.loadtxt(DATA, delimiter=",")
    assert tr.t[-1] == pytest.approx(d[-1, 0])
    r, v, _ = tr.ecef()
    lat, lon, _ = ecef_to_geodetic(r)
    v_n = np.einsum("nji,nj->ni", dcm_en_ned(lat, lon), v)
    # the file's own velocity columns (unused by the reader) against the position spline
    assert np.abs(v_n - d[: len(v_n), 4:7]).max() < 0.01
    np.testing.assert_allclose(np.degrees(lat[[0, -1]]), d[[0, -1], 1], atol=1e-9)


def test_groves_format_rejects_header(tmp_path):
    from deepnav.trajectory.from_file import TrajectoryFileError, read_trajectory_table
    p = tmp_path / "p.csv"
    p.write_text("t,lat,lon\n" + "\n".join(f"{i},51,0,10,0,0,0,0,0,0" for i in range(8)))
    with pytest.raises(TrajectoryFileError, match="line 1"):
        read_trajectory_table(p, "groves")
    p.write_text("\n".join(f"{i},51,0,10,0,0,0,0,0" for i in range(8)))
    with pytest.raises(TrajectoryFileError, match="9 fields"):
        read_trajectory_table(p, "groves")
