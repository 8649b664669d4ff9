"""Generic CSV IMU reader: units, axes, rate -> increment, quality checks, bad input."""
import pickle

import numpy as np
import pytest

from deepnav.constants import DEG, DEG_PER_H, G0, MG
from deepnav.io.errors import InputError
from deepnav.io.imu_readers import ImuLayout, axes_matrix, read_imu_csv

HDR = "time,gx,gy,gz,ax,ay,az\n"


def write(tmp_path, rows, name="run.csv", header=HDR):
    p = tmp_path / name
    p.write_text(header + "".join(",".join(str(v) for v in r) + "\n" for r in rows))
    return p


def static_rows(n=20, dt=0.01, g=(0.5, -0.25, 2.0), a=(0.0, 0.1, -1.0), t0=100.0):
    return [[round(t0 + k * dt, 6), *g, *a] for k in range(n)]


def test_input_error_format_and_pickle():
    e = InputError("/some/dir/run.csv", 12, "gx", "expected a number,\n got 'abc'")
    assert str(e) == "run.csv, line 12, column 'gx': expected a number, got 'abc'"
    assert isinstance(e, ValueError) and (e.file, e.line, e.field) == ("run.csv", 12, "gx")
    e2 = pickle.loads(pickle.dumps(e))
    assert str(e2) == str(e) and e2.line == 12


def test_rate_to_increment_uses_actual_dt_and_units(tmp_path):
    rows = static_rows(10, dt=0.01)
    rows[5][0] = round(rows[4][0] + 0.012, 6)  # irregular but < 1.5 dt: no gap
    for r in rows[6:]:
        r[0] = round(r[0] + 0.002, 6)
    p = write(tmp_path, rows)
    lay = ImuLayout(kind="rate", gyro_unit="deg/s", accel_unit="g")
    log = read_imu_csv(p, lay)
    dt = np.diff([r[0] for r in rows])
    assert log.rate_hz == pytest.approx(100.0)
    np.testing.assert_allclose(log.dtheta_b[1:, 0], 0.5 * DEG * dt, rtol=1e-12)
    np.testing.assert_allclose(log.dtheta_b[0], np.array([0.5, -0.25, 2.0]) * DEG * 0.01, rtol=1e-12)
    np.testing.assert_allclose(log.dv_b[5], np.array([0.0, 0.1, -1.0]) * G0 * 0.012, rtol=1e-9)
    assert log.quality.ok and len(log) == 10
    np.testing.assert_allclose(log.intervals[1:], dt)


def test_increment_units_and_axis_mapping(tmp_path):
    p = write(tmp_path, static_rows(5, g=(1.0, 2.0, 3.0), a=(0.1, 0.2, 0.3)))
    lay = ImuLayout(kind="increment", gyro_unit="arcsec", accel_unit="m/s", axes=("y", "x", "-z"))
    log = read_imu_csv(p, lay, body="frd")
    np.testing.assert_allclose(log.dtheta_b[0], np.array([2.0, 1.0, -3.0]) * DEG / 3600)
    np.testing.assert_allclose(log.dv_b[0], [0.2, 0.1, -0.3])
    M = axes_matrix(["z", "x", "y"])
    np.testing.assert_array_equal(M @ [1, 2, 3], [3, 1, 2])


@pytest.mark.parametrize("axes", [("x", "y", "-z"), ("y", "x", "z"), ("-z", "x", "y"), ("-x", "-y", "-z")])
def test_left_handed_axes_refused(axes):
    """A signed permutation with determinant -1 is a mirror: refused, naming the field
    and proposing the right-handed mapping."""
    with pytest.raises(InputError) as ei:
        axes_matrix(axes)
    assert ei.value.field == "axes" and "left-handed" in str(ei.value)
    with pytest.raises(InputError):
        ImuLayout(axes=axes)


@pytest.mark.parametrize("axes", [("x", "y", "z"), ("y", "x", "-z"), ("-x", "-y", "z"), ("x", "-y", "-z"),
                                  ("z", "x", "y")])
def test_right_handed_axes_are_rotations(axes):
    M = axes_matrix(axes)
    np.testing.assert_allclose(M @ M.T, np.eye(3))
    assert np.linalg.det(M) == pytest.approx(1.0)
    # a rotation maps the cross product to the cross product (a mirror flips it)
    a, b = np.array([0.3, -1.2, 0.7]), np.array([2.0, 0.1, -0.4])
    np.testing.assert_allclose(np.cross(M @ a, M @ b), M @ np.cross(a, b))


def test_time_scales_declared(tmp_path):
    with pytest.raises(InputError) as ei:
        ImuLayout(time_scale="gps_weird")
    assert ei.value.field == "time_scale"
    with pytest.raises(InputError) as ei:
        ImuLayout(time_scale="gps_week_sow")          # needs the week column
    assert ei.value.field == "week"
    p = tmp_path / "wk.csv"
    p.write_text("week,time,gx,gy,gz,ax,ay,az\n" + "".join(
        f"2374,{604799.98 + 0.01 * k:.2f},0,0,0,0,0,-9.8\n" if k < 2 else
        f"2375,{0.01 * (k - 2):.2f},0,0,0,0,0,-9.8\n" for k in range(6)))
    log = read_imu_csv(p, ImuLayout(time_scale="gps_week_sow", week="week"))
    np.testing.assert_allclose(np.diff(log.t), 0.01, atol=1e-6)       # continuous over the week end
    assert log.t[2] == pytest.approx(2375 * 604800.0) and log.time_scale == "gps_week_sow"


def test_columns_by_index_and_whitespace(tmp_path):
    p = tmp_path / "raw.txt"
    p.write_text("# comment\n" + "".join(f"{k * 0.005:.3f} 1 2 3 4 5 6 99\n" for k in range(6)))
    lay = ImuLayout(kind="rate", gyro_unit="deg/h", accel_unit="mg", time=0, gx=1, gy=2, gz=3,
                    ax=4, ay=5, az=6, delimiter=None, header_rows=0)
    log = read_imu_csv(p, lay)
    np.testing.assert_allclose(log.dtheta_b[2], np.array([1, 2, 3]) * DEG_PER_H * 0.005)
    np.testing.assert_allclose(log.dv_b[2], np.array([4, 5, 6]) * MG * 0.005)
    assert log.rate_hz == pytest.approx(200.0)


@pytest.mark.parametrize("kw,field", [
    (dict(gyro_unit="deg/min"), "gyro_unit"),
    (dict(accel_unit="ft/s^2"), "accel_unit"),
    (dict(kind="increment", gyro_unit="deg/s", accel_unit="m/s"), "gyro_unit"),
    (dict(kind="rate", accel_unit="m/s"), "accel_unit"),
    (dict(kind="angles"), "kind"),
    (dict(axes=("x", "x", "z")), "axes"),
    (dict(axes=("x", "y", "w")), "axes"),
])
def test_bad_layout_names_field(kw, field):
    with pytest.raises(InputError) as ei:
        ImuLayout(**kw)
    assert ei.value.field == field and f"'{field}'" in str(ei.value)


def test_quality_error_policy_locates_first_bad_row(tmp_path):
    rows = static_rows(30)
    rows[7][0] = rows[6][0]                 # duplicate stamp at data row 7 -> file line 9
    p = write(tmp_path, rows)
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, ImuLayout(rate_hz=100.0))
    e = ei.value
    assert (e.file, e.line, e.field) == ("run.csv", 9, "time")
    assert "1 duplicate" in str(e) and "\n" not in str(e)


def test_quality_bridge_policy(tmp_path):
    rows = static_rows(40)
    rows[5][0] = rows[4][0]                 # duplicate -> dropped
    rows[10][0] = rows[8][0] - 0.001        # backwards -> dropped
    rows[15][3] = "nan"                     # NaN row -> dropped, makes a gap
    for r in rows[25:]:                     # a 50 ms hole before row 25
        r[0] = round(r[0] + 0.05, 6)
    rows[30][6] = -20.0                     # accel z saturated (limit 16)
    p = write(tmp_path, rows)
    lay = ImuLayout(kind="rate", rate_hz=100.0, accel_saturation=16.0)
    log = read_imu_csv(p, lay, on_bad="bridge")
    q = log.quality
    by = {i.kind: i for i in q.issues}
    assert set(by) == {"duplicate", "non_increasing", "nan", "gap", "saturated"}
    assert (by["duplicate"].count, by["duplicate"].first_row, by["duplicate"].first_line) == (1, 5, 7)
    assert by["non_increasing"].first_row == 10
    assert by["nan"].first_line == 17 and by["nan"].field == "gz"
    # gaps: after the dropped duplicate (row 6), backwards (row 11) and NaN (row 16) rows, and the hole
    assert by["gap"].count == 4 and by["gap"].first_row == 6 and by["saturated"].first_row == 30
    assert q.n_read == 40 and q.n_kept == 37 == len(log)
    assert np.all(np.diff(log.t) > 0)
    # rate held over the gap: increment of the sample ending the 60 ms hole = rate * dt
    k = int(np.argmax(np.diff(log.t))) + 1
    assert log.t[k] - log.t[k - 1] == pytest.approx(0.06)
    assert log.dtheta_b[k, 0] == pytest.approx(0.5 * 0.06)
    assert q.flagged[k] and q.flagged.sum() == 5
    assert "gap" in q.summary()


def test_increment_gap_rate_held(tmp_path):
    # a 30 ms hole in a 100 Hz increment log = 3 samples lost: the gap-ending sample's
    # rate is held over them (1 + 3 = 4 x its increment; before H7 the 3 increments were
    # simply missing, a free fall of the lost time in the accelerometers)
    rows = static_rows(10, g=(1e-3, 0, 0))
    for r in rows[5:]:
        r[0] = round(r[0] + 0.03, 6)
    p = write(tmp_path, rows)
    lay = ImuLayout(kind="increment", gyro_unit="rad", accel_unit="m/s", rate_hz=100.0)
    log = read_imu_csv(p, lay, on_bad="bridge")
    assert log.dtheta_b[5, 0] == pytest.approx(4e-3) and log.quality.flagged[5]
    assert np.all(log.dtheta_b[[4, 6], 0] == 1e-3)
    # a late stamp (complete increments: the grid resumes) is flagged but kept as recorded
    rows = static_rows(10, g=(1e-3, 0, 0))
    rows[5][0] = round(rows[5][0] + 0.006, 6)          # 16 ms then 4 ms
    p = write(tmp_path, rows)
    log = read_imu_csv(p, lay, on_bad="bridge")
    assert log.quality.flagged[5] and log.dtheta_b[5, 0] == 1e-3


def test_header_units_checked(tmp_path):
    p = write(tmp_path, static_rows(5), header="time[s],gx[deg/s],gy,gz,ax,ay,az\n")
    read_imu_csv(p, ImuLayout(gyro_unit="deg/s"))  # agrees
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, ImuLayout(gyro_unit="rad/s"))
    assert (ei.value.line, ei.value.field) == (1, "gx")


# ---------------------------------------------------------------- reliability: bad files
def _check(e, file, line, field):
    assert (e.file, e.line, e.field) == (file, line, field), str(e)
    s = str(e)
    assert "\n" not in s and file in s and f"line {line}" in s and f"'{field}'" in s


def test_truncated_file(tmp_path):
    p = write(tmp_path, static_rows(8))
    text = p.read_text()
    p.write_text(text[: text.rfind(",", 0, len(text) - 8)])  # cut inside the last row
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, ImuLayout())
    _check(ei.value, "run.csv", 9, "ay")
    p.write_text(HDR)  # header only
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, ImuLayout())
    _check(ei.value, "run.csv", 2, "time")


def test_wrong_column_count(tmp_path):
    rows = static_rows(6)
    rows[3] = rows[3][:5]
    p = write(tmp_path, rows)
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, ImuLayout())
    _check(ei.value, "run.csv", 5, "ay")
    rows = static_rows(6)
    rows[2] = rows[2] + [7]
    p = write(tmp_path, rows)
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, ImuLayout())
    _check(ei.value, "run.csv", 4, "#8")


def test_text_in_numeric_field(tmp_path):
    rows = static_rows(15)
    rows[10][1] = "abc"
    p = write(tmp_path, rows)
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, ImuLayout())
    _check(ei.value, "run.csv", 12, "gx")
    assert str(ei.value) == "run.csv, line 12, column 'gx': expected a number, got 'abc'"


def test_wrong_unit_declared_in_header(tmp_path):
    p = write(tmp_path, static_rows(5), header="time,gx,gy,gz,ax,ay[furlong/s^2],az\n")
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, ImuLayout())
    _check(ei.value, "run.csv", 1, "ay")
    assert "unknown unit 'furlong/s^2'" in str(ei.value)


def test_missing_header_column(tmp_path):
    p = write(tmp_path, static_rows(5), header="time,wx,gy,gz,ax,ay,az\n")
    with pytest.raises(InputError) as ei:
        read_imu_csv(p, ImuLayout())
    _check(ei.value, "run.csv", 1, "gx")
