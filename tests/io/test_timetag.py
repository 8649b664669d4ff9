"""RTKLIB stream time-tag files: format, line receive times, robust tick -> GPST fit, bad tags."""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from deepnav.io.errors import InputError
from deepnav.io.timetag import GPST_UNIX_OFFSET, fit_tick_to_gpst, line_receive_times, read_tag, stamp_stream_lines

DRIVE = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "drive-0708"


def _write_tag(path, start_unix, records, header=b"TIMETAG RTKLIB demo5", tick_open=12345):
    s_int = int(np.floor(start_unix))
    with open(path, "wb") as f:
        f.write(header.ljust(60, b"\0"))
        f.write(struct.pack("<I", tick_open))
        f.write(struct.pack("<Id", s_int, start_unix - s_int))
        for ms, off in records:
            f.write(struct.pack("<II", int(ms), int(off)))


def _stream(tmp_path, n=400, rate_err=20e-6, t_gps0=1436038461.0, latency=0.012, jitter=0.006, crlf=False,
            seed=1):
    """A 100 Hz IMU CSV whose lines carry a ms tick; received in chunks of 1-3 lines with a
    latency of ``latency`` + U(0, jitter) s. Returns (csv, tag, tick_s, true sample GPST)."""
    rng = np.random.default_rng(seed)
    tick = 5000.0 + 10.0 * np.arange(n)                    # ms since IMU power-up
    t_true = t_gps0 + (tick - tick[0]) * 1e-3 * (1 + rate_err)   # sample time, GPST s since GPS epoch
    eol = "\r\n" if crlf else "\n"
    lines = [f"0.1,0.0,1.0,0.01,0.02,0.03,{int(k)}{eol}" for k in tick]
    data = "".join(lines).encode()
    ends = np.cumsum([len(s.encode()) for s in lines])     # offset after each line
    recv = t_true + latency + rng.uniform(0, jitter, n)
    start = t_gps0 - 0.2 + GPST_UNIX_OFFSET                # tag start, GPST as Unix seconds
    recs, i = [], 0
    expect = np.empty(n)                                   # receive time of each line (its chunk's)
    while i < n:
        j = min(n, i + int(rng.integers(1, 4)))
        ms = round((recv[j - 1] - (start - GPST_UNIX_OFFSET)) * 1000)
        recs.append((ms, ends[j - 1]))
        expect[i:j] = start - GPST_UNIX_OFFSET + ms * 1e-3
        i = j
    csv = tmp_path / "imu.csv"
    csv.write_bytes(data if not crlf else data.replace(b"\r\n", b"\n"))   # crlf: converted after logging
    tag = tmp_path / "imu.csv.tag"
    _write_tag(tag, start, recs)
    _stream.expect = expect
    return csv, tag, tick * 1e-3, t_true


def test_tag_roundtrip_and_line_receive_times(tmp_path):
    csv, tag, tick, t_true = _stream(tmp_path)
    tg = read_tag(tag)
    assert tg.header == "TIMETAG RTKLIB demo5" and tg.tick_open == 12345
    end, t, lines, info = line_receive_times(tg, csv)
    assert len(lines) == 400 and not info["crlf_restored"]
    # each line is complete when the chunk holding its newline arrives
    np.testing.assert_allclose(t, _stream.expect, atol=1e-6)
    assert np.all(t - t_true >= 0.011)


def test_fit_recovers_clock_rate_and_offset(tmp_path):
    csv, tag, tick, t_true = _stream(tmp_path, n=20000, rate_err=50e-6)
    fit, info = stamp_stream_lines(csv, tag, tick_column=6)
    # rate of the IMU clock against GPST over 200 s: 50 ppm
    assert (fit.b - 1.0) * 1e6 == pytest.approx(50.0, abs=3.0)
    # the fitted line = sample time + the typical transport delay: 12 ms + 3 ms mean jitter + the
    # chunking (a line waits for the last line of its 1-3 line chunk: (1*0 + 2*5 + 3*10) / 6 = 6.7 ms
    # on average over lines) = 21.7 ms
    off = fit(tick) - t_true
    assert np.median(off) == pytest.approx(0.0217, abs=1.5e-3)
    assert np.ptp(off) < 2e-3                               # a straight line: no jitter left in the stamps
    # residual spread: uniform jitter (sigma 1.7 ms) + chunk wait (0/10/20 ms with weights 3/2/1:
    # sigma 7.45 ms) -> 7.6 ms
    assert fit.rms == pytest.approx(7.6e-3, abs=0.8e-3) and fit.p99 - fit.p01 < 0.03
    assert info["lines_with_tick"] == 20000


def test_robust_fit_ignores_outliers():
    rng = np.random.default_rng(3)
    x = np.arange(20000) * 0.01                             # 200 s of ticks
    y = 100.0 + 1.00005 * x + rng.uniform(0.0, 0.004, x.size)
    y[::50] += 0.5                                          # late chunks (a stalled USB transfer)
    f = fit_tick_to_gpst(x, y)
    assert f.n_out == 400
    assert (f.b - 1.0) * 1e6 == pytest.approx(50.0, abs=1.0)   # least squares with the outliers: off by ~10x
    assert f(x[10000]) == pytest.approx(100.002 + 1.00005 * x[10000], abs=3e-4)


def test_crlf_converted_stream_is_recognised(tmp_path):
    csv, tag, tick, t_true = _stream(tmp_path, crlf=True)
    end, t, lines, info = line_receive_times(read_tag(tag), csv)
    assert info["crlf_restored"]
    np.testing.assert_allclose(t, _stream.expect, atol=1e-6)


def test_tag_beyond_stream_size_is_refused(tmp_path):
    csv, tag, tick, t_true = _stream(tmp_path)
    csv.write_bytes(csv.read_bytes()[:5000])               # a different / truncated stream
    with pytest.raises(InputError) as ei:
        line_receive_times(read_tag(tag), csv)
    assert ei.value.file == "imu.csv.tag" and ei.value.field.startswith("record ")
    assert "beyond the size of imu.csv" in str(ei.value)


@pytest.mark.parametrize("bad", ["ms_back", "offset_back", "truncated", "header", "short"])
def test_bad_tag_files(tmp_path, bad):
    p = tmp_path / "x.tag"
    recs = [(10, 100), (20, 200), (30, 300), (40, 400)]
    if bad == "ms_back":
        recs[2] = (15, 300)
    if bad == "offset_back":
        recs[3] = (40, 250)
    _write_tag(p, 1.7e9, recs, header=b"NOT A TAG" if bad == "header" else b"TIMETAG RTKLIB demo5")
    if bad == "truncated":
        p.write_bytes(p.read_bytes()[:-3])
    if bad == "short":
        p.write_bytes(p.read_bytes()[:50])
    with pytest.raises(InputError) as ei:
        read_tag(p)
    assert ei.value.file == "x.tag"
    if bad in ("ms_back", "offset_back"):
        assert ei.value.field == ("record 2" if bad == "ms_back" else "record 3")
        assert "backwards" in ei.value.reason
    if bad == "truncated":
        assert ei.value.field == "record 3"


def test_drive_0708_tag():
    csv, tag = DRIVE / "imu_1934.csv", DRIVE / "imu_1934.csv.tag"
    if not csv.is_file() or not tag.is_file():
        pytest.skip(f"real data absent: {DRIVE}")
    tg = read_tag(tag)
    # README: start 19:34:21.854 GPST on 2025-07-08 (GPS week 2374, Tuesday)
    sow = tg.start_gps_s - 2374 * 604800.0
    assert sow == pytest.approx(2 * 86400 + 19 * 3600 + 34 * 60 + 21.854, abs=1e-6)
    fit, info = stamp_stream_lines(csv, tag, tick_column=6)
    assert info["crlf_restored"]               # the shared copy has LF line ends, the tag counts CRLF
    assert info["n_lines"] == 54860 == info["lines_received"]
    assert abs(fit.b - 1.0) < 50e-6            # MEMS board clock: 13 ppm against GPST
    assert fit.p99 - fit.p01 < 0.02            # receive jitter +-8 ms about the line
