"""Trajectories from CSV/Parquet: round trip against a segment truth, and clear errors."""
import numpy as np
import pytest

from deepnav.attitude import dcm_to_rotvec
from deepnav.constants import DEG
from deepnav.trajectory import (
    Accelerate,
    Climb,
    Straight,
    TrajectoryFileError,
    Turn,
    segment_truth,
    truth_from_file,
    write_trajectory,
)

START = (34.0 * DEG, 108.0 * DEG, 500.0, 30.0 * DEG)
HEADER = "t,lat_deg,lon_deg,h_m,roll_deg,pitch_deg,yaw_deg\n"


@pytest.fixture(scope="module")
def seg_truth():
    segs = [Straight(5.0), Accelerate(10.0, 20.0), Turn(90 * DEG, rate=5 * DEG),
            Climb(200.0, fpa=5 * DEG), Straight(5.0)]
    return segment_truth(segs, *START, speed0=60.0)


@pytest.mark.parametrize("ext,ecef", [("csv", False), ("parquet", False), ("csv", True)])
def test_round_trip_10hz(tmp_path, seg_truth, ext, ecef):
    tr = seg_truth
    p = write_trajectory(tr, tmp_path / f"traj.{ext}", step=20, ecef=ecef)   # 10 Hz
    tb = truth_from_file(p, rate_hz=200.0)
    n = tb.n_samples
    assert n == (tr.n_samples - 1) // 20 * 20 + 1           # up to the last 10 Hz record
    r1, v1, C1 = (x[:n] for x in tr.ecef())
    r2, v2, C2 = tb.ecef()
    assert np.abs(r1 - r2).max() < 1e-3                      # m
    assert np.abs(v1 - v2).max() < 1e-3                      # m/s
    att = np.linalg.norm(dcm_to_rotvec(np.swapaxes(C1, 1, 2) @ C2), axis=1)
    assert att.max() < 1e-4                                  # rad (spline of 10 Hz angles)
    assert np.abs(tr.f_b[:n] - tb.f_b).max() < 0.01          # m/s^2
    assert np.abs(tr.w_ib_b[:n] - tb.w_ib_b).max() < 0.01    # rad/s
    # over the whole profile the increments add up to the same velocity/angle change
    assert np.abs(tr.dv_b[:n - 1].sum(0) - tb.dv_b.sum(0)).max() < 0.01
    # same launch frame (start point and initial heading)
    assert tb.frame.lat0 == pytest.approx(START[0], abs=1e-12)
    assert tb.frame.azimuth == pytest.approx(START[3], abs=1e-9)


def test_file_truth_is_self_consistent(tmp_path, seg_truth, strapdown_ref):
    p = write_trajectory(seg_truth, tmp_path / "traj.csv", step=20)
    tb = truth_from_file(p, rate_hz=200.0)
    f_l = np.einsum("nij,nj->ni", tb.C_lb, tb.f_b)
    assert np.abs(tb.a_l - tb.frame.gravitation_l(tb.r_l) - f_l).max() < 1e-9
    er, ev, ea = strapdown_ref(tb)
    assert er < 0.05 and ev < 2e-3 and ea < 1e-8


def test_time_offset_and_smoothing(tmp_path, seg_truth):
    p = write_trajectory(seg_truth, tmp_path / "traj.csv", step=20)
    lines = p.read_text().splitlines()
    rows = [l.split(",") for l in lines[1:]]
    rng = np.random.default_rng(5)
    with open(tmp_path / "noisy.csv", "w") as fh:
        fh.write("# a comment line\n" + "time,lat,lon,h,roll,pitch,yaw,extra\n")
        for r in rows:      # 5 cm noise per axis
            lat = float(r[1]) + rng.normal(0, 0.05) / 6.37e6 / DEG
            lon = float(r[2]) + rng.normal(0, 0.05) / 6.37e6 / DEG / np.cos(START[0])
            h = float(r[3]) + rng.normal(0, 0.05)
            fh.write(f"{float(r[0]) + 1000.0},{float(lat)!r},{float(lon)!r},{h},"
                     f"{r[4]},{r[5]},{r[6]},x\n")
    tb = truth_from_file(tmp_path / "noisy.csv", pos_sigma_m=0.05)
    assert tb.meta["t0_file"] == pytest.approx(1000.0)
    assert tb.t[0] == 0.0
    r = tb.ecef()[0]
    r0 = seg_truth.ecef()[0][: r.shape[0]]
    err = np.linalg.norm(r - r0, axis=1)
    assert np.sqrt(np.mean(err ** 2)) < 0.05 and err.max() < 0.15     # m: below the noise
    assert np.all(np.isfinite(tb.f_b))


def _write(path, body, header=HEADER):
    path.write_text(header + body)
    return path


GOOD = "".join(f"{0.1 * i},34.0,108.0,{500 + i},0,1,30\n" for i in range(10))


def test_error_missing_column(tmp_path):
    p = _write(tmp_path / "a.csv", GOOD.replace(",30\n", "\n"),
               header="t,lat_deg,lon_deg,h_m,roll_deg,pitch_deg\n")
    with pytest.raises(TrajectoryFileError, match=r"a\.csv: missing column\(s\) yaw_deg"):
        truth_from_file(p)


def test_error_non_increasing_time(tmp_path):
    body = GOOD.replace("0.5,34.0", "0.3,34.0")
    p = _write(tmp_path / "b.csv", body)
    with pytest.raises(TrajectoryFileError, match=r"b\.csv, line 7, column 't': time 0\.3"):
        truth_from_file(p)


def test_error_text_in_numeric_field(tmp_path):
    body = GOOD.replace("34.0,108.0,503", "34.0,abc,503")
    p = _write(tmp_path / "c.csv", body)
    with pytest.raises(TrajectoryFileError, match=r"c\.csv, line 5, column 'lon_deg': 'abc'"):
        truth_from_file(p)


def test_error_ragged_and_parquet_text(tmp_path):
    p = _write(tmp_path / "d.csv", GOOD + "1.0,34.0\n")
    with pytest.raises(TrajectoryFileError, match=r"d\.csv, line 12: 2 fields"):
        truth_from_file(p)
    import pyarrow as pa
    import pyarrow.parquet as pq
    cols = {k: [float(i) for i in range(10)] for k in
            ("t", "lat_deg", "lon_deg", "h_m", "roll_deg", "pitch_deg")}
    cols["yaw_deg"] = ["1"] * 4 + ["north"] + ["1"] * 5
    pq.write_table(pa.table(cols), tmp_path / "e.parquet")
    with pytest.raises(TrajectoryFileError, match=r"e\.parquet, row 4, column 'yaw_deg'"):
        truth_from_file(tmp_path / "e.parquet")


def test_error_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.csv"):
        truth_from_file(tmp_path / "nope.csv")
