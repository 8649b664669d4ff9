"""RINEX observation reader: the real station file (2.10), synthetic 2.11 and 3.04
files with continuation lines, missing values and events, and refusals that name
file, line and field."""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from deepnav.gnss.errors import FormatError
from deepnav.gnss.rinex_obs import read_rinex_obs

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
STATION = DATA / "station-0759-2005-04-02"


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared real data not available: {path}")
    return path


def _h(text: str, label: str) -> str:
    return f"{text:<60}{label}"


def _o(v=None, lli=" ", ssi=" "):
    return " " * 16 if v is None else f"{v:14.3f}{lli}{ssi}"


# ----------------------------------------------------------------------- real file
def test_station_file():
    p = need(STATION / "07590920.05o")
    t = time.perf_counter()
    o = read_rinex_obs(p)
    assert time.perf_counter() - t < 1.0
    assert o.version == 2.10 and o.marker == "0759"
    np.testing.assert_array_equal(o.approx_pos_e, [-3976219.5082, 3382372.5671, 3652512.9849])
    assert o.interval_s == 30.0
    assert o.obs_types["G"] == ("L1", "C1", "L2", "P2")
    assert o.n_epochs == 120                       # the trailing event (flag 4) is skipped
    assert o.week[0] == 1316 and o.sow[0] == 518400.0
    assert o.sow[-1] == pytest.approx(518400.0 + 119 * 30 + 0.005, abs=1e-9)   # tag as written
    assert np.all(o.flag == 0)
    assert o.sats == ("G01", "G03", "G04", "G07", "G08", "G11", "G19", "G20", "G23", "G24", "G28")
    j = o.sat_index("G03")
    assert o.obs["L1"][0, j] == 55923622.160
    assert o.obs["C1"][0, j] == 24767686.375
    assert o.obs["L2"][0, j] == 43647388.242 and o.lli["L2"][0, j] == 4   # AS flag (bit 2)
    assert o.obs["P2"][0, j] == 24767684.822
    assert np.isnan(o.obs["C1"][0, o.sat_index("G01")])   # G01 not in the first epoch
    pr = o.pseudorange_l1()
    assert np.array_equal(np.isfinite(pr), np.isfinite(o.obs["C1"]))
    assert np.all(np.isnan(o.doppler_l1()))


# ----------------------------------------------------------------------- synthetic 2.11
def _rinex2(n_sats=13, bad_value=False, bad_month=False, truncate=False):
    types = ["C1", "L1", "D1", "S1", "P2", "L2"]
    lines = [
        _h("     2.11           OBSERVATION DATA    M (MIXED)", "RINEX VERSION / TYPE"),
        _h("TEST", "MARKER NAME"),
        _h("  1000000.0000  2000000.0000  3000000.0000", "APPROX POSITION XYZ"),
        _h(f"{len(types):6d}" + "".join(f"{t:>6}" for t in types), "# / TYPES OF OBSERV"),
        _h("  2010     7     1     0     0    0.0000000     GPS", "TIME OF FIRST OBS"),
        _h("", "END OF HEADER"),
    ]
    sats = [f"G{k + 1:2d}" for k in range(n_sats - 1)] + ["R 5"]
    for e, sec in enumerate((0.0, 1.0)):
        mo = 13 if (bad_month and e == 1) else 7
        head = f" 10 {mo:2d}  1  0  0{sec:11.7f}  0{len(sats):3d}"
        s = "".join(sats)
        first = head + s[:36]
        first = f"{first:<68}{-0.000123456:12.9f}"
        lines.append(first)
        rest = s[36:]
        while rest:
            lines.append(" " * 32 + rest[:36])
            rest = rest[36:]
        for k, sat in enumerate(sats):
            c1 = 2.0e7 + 1000.0 * k + e
            vals = [_o(c1), _o(1.05e8 + k, "1", "7"), _o(-1234.5 + k), _o(45.0),
                    _o(None), _o(8.2e7 + k)]
            if bad_value and e == 1 and k == 2:
                vals[0] = "  2000x000.000  "
            lines.append("".join(vals[:5]))
            lines.append("".join(vals[5:]))
    # an event epoch with two header records, to be skipped
    lines.append(" 10  7  1  0  0  2.0000000  4  2")
    lines.append(_h("COMMENT IN EVENT", "COMMENT"))
    lines.append(_h("ANOTHER", "COMMENT"))
    if truncate:
        lines = lines[:-8]
    return "\n".join(lines) + "\n"


def test_rinex2_continuation_lines_and_values(tmp_path):
    p = tmp_path / "test.10o"
    p.write_text(_rinex2())
    o = read_rinex_obs(p)
    assert o.n_epochs == 2 and len(o.sats) == 13
    assert o.sats[-1] == "R05" and o.sats[0] == "G01"
    assert o.week[0] == 1590 and o.sow[1] - o.sow[0] == 1.0
    assert o.rx_clock_s[0] == pytest.approx(-0.000123456)
    j = o.sat_index("G03")
    assert o.obs["C1"][1, j] == 2.0e7 + 2000.0 + 1
    assert o.obs["D1"][0, j] == -1232.5 and o.obs["S1"][0, j] == 45.0
    assert o.lli["L1"][0, j] == 1 and o.ssi["L1"][0, j] == 7
    assert np.isnan(o.obs["P2"]).all() and o.obs["L2"][0, j] == 8.2e7 + 2
    assert o.doppler_l1()[0, j] == -1232.5


def test_rinex2_errors_name_file_line_field(tmp_path):
    p = tmp_path / "bad.10o"
    p.write_text(_rinex2(bad_value=True))
    with pytest.raises(FormatError) as ei:
        read_rinex_obs(p)
    e = ei.value
    assert e.field == "C1" and e.file == "bad.10o"
    line = p.read_text().splitlines()[e.line - 1]
    assert "2000x000.000" in line
    assert "bad.10o, line" in str(e)

    p.write_text(_rinex2(bad_month=True))
    with pytest.raises(FormatError, match="field 'epoch'"):
        read_rinex_obs(p)
    p.write_text(_rinex2(truncate=True))
    with pytest.raises(FormatError, match="file ends"):
        read_rinex_obs(p)
    p.write_text("\n".join(_rinex2().splitlines()[:5]) + "\n")
    with pytest.raises(FormatError, match="END OF HEADER"):
        read_rinex_obs(p)


def test_navigation_file_is_refused(tmp_path):
    p = tmp_path / "x.10n"
    p.write_text(_h("     2.10           N: GPS NAV DATA", "RINEX VERSION / TYPE") + "\n")
    with pytest.raises(FormatError, match="not an observation file"):
        read_rinex_obs(p)
    p.write_text("garbage\n")
    with pytest.raises(FormatError, match="line 1"):
        read_rinex_obs(p)


# ----------------------------------------------------------------------- synthetic 3.04
def _rinex3(bad_sat=False):
    lines = [
        _h("     3.04           OBSERVATION DATA    M (MIXED)", "RINEX VERSION / TYPE"),
        _h("MARK3", "MARKER NAME"),
        _h("  -3976219.5082  3382372.5671  3652512.9849"[1:], "APPROX POSITION XYZ"),
        _h("G    4 C1C L1C D1C S1C", "SYS / # / OBS TYPES"),
        _h("E   14 C1C L1C D1C S1C C5Q L5Q D5Q S5Q C7Q L7Q D7Q S7Q C8Q", "SYS / # / OBS TYPES"),
        _h("       L8Q", "SYS / # / OBS TYPES"),
        _h("     1.000", "INTERVAL"),
        _h("  2023     3    14     0     0    0.0000000     GPS", "TIME OF FIRST OBS"),
        _h("", "END OF HEADER"),
    ]
    for e in range(3):
        flag = 0
        lines.append(f"> 2023 03 14 00 00{float(e):11.7f}  {flag}{3:3d}{'':6}{1e-9 * e:15.12f}")
        lines.append("G05" + _o(2.1e7 + e) + _o(1.1e8, "0", "8") + _o(-500.25) + _o(48.0))
        sat = "X12" if (bad_sat and e == 2) else "G12"
        lines.append(sat + _o(2.2e7 + e) + _o(None) + _o(None) + _o(41.5))
        lines.append("E11" + "".join(_o(2.3e7 + q) for q in range(13)) + _o(1.0))
    return "\n".join(lines) + "\n"


def test_rinex3_values_per_system(tmp_path):
    p = tmp_path / "TEST00XXX_R_20230730000_01H_01S_MO.rnx"
    p.write_text(_rinex3())
    o = read_rinex_obs(p)
    assert o.version == 3.04 and o.marker == "MARK3"
    assert o.obs_types["E"][-1] == "L8Q" and len(o.obs_types["E"]) == 14
    assert o.sats == ("G05", "G12", "E11")
    assert o.n_epochs == 3 and o.interval_s == 1.0
    g5, g12, e11 = (o.sat_index(s) for s in o.sats)
    assert o.obs["C1C"][2, g5] == 2.1e7 + 2
    assert o.obs["D1C"][0, g5] == -500.25 and o.ssi["L1C"][0, g5] == 8 and o.lli["L1C"][0, g5] == 0
    assert np.isnan(o.obs["L1C"][0, g12]) and o.obs["S1C"][1, g12] == 41.5
    assert o.obs["L8Q"][0, e11] == 1.0 and np.isnan(o.obs["C5Q"][0, g5])
    assert o.rx_clock_s[2] == pytest.approx(2e-9)
    pr = o.pseudorange_l1()
    assert pr[0, e11] == 2.3e7 and pr[1, g12] == 2.2e7 + 1


def test_rinex3_bad_satellite_named(tmp_path):
    p = tmp_path / "bad.rnx"
    p.write_text(_rinex3(bad_sat=True))
    with pytest.raises(FormatError) as ei:
        read_rinex_obs(p)
    assert ei.value.field == "satellite"
    assert p.read_text().splitlines()[ei.value.line - 1].startswith("X12")


# ----------------------------------------------------------------------- fast path
def _syn2(n_ep=40, types=("C1", "L1", "D1", "S1", "P2", "L2", "D2", "S2"), tsys="GPS",
          clock=True, n_sat=14, sec0=0.0, step=30.0, extra=None, first_late=False):
    """A RINEX 2.11 file: ``n_sat`` satellites (continuation lines past 12), ``types``
    (two record lines past 5), receiver clock offsets, seconds with 7 decimals, blank
    lines between some epochs, TIME OF FIRST OBS in ``tsys`` (5 min after the first
    epoch if ``first_late``); ``extra(e, lines)`` may add event records or damage an
    epoch."""
    import datetime as dt
    rng = np.random.default_rng(n_ep + len(types))
    t0 = dt.datetime(2010, 7, 1, 23, 50) + dt.timedelta(seconds=sec0)
    f = t0 + dt.timedelta(minutes=5 if first_late else 0)
    lines = [_h("     2.11           OBSERVATION DATA    M (MIXED)", "RINEX VERSION / TYPE"),
             _h("SYN0", "MARKER NAME"),
             _h(" -3976219.5082  3382372.5671  3652512.9849", "APPROX POSITION XYZ"),
             _h(f"{len(types):6d}" + "".join(f"{t:>6s}" for t in types[:9]), "# / TYPES OF OBSERV"),
             _h(f"{f.year:6d}{f.month:6d}{f.day:6d}{f.hour:6d}{f.minute:6d}"
                f"{f.second + f.microsecond / 1e6:13.7f}     {tsys}", "TIME OF FIRST OBS"),
             _h("", "END OF HEADER")]
    sats = [f"G{k:2d}" for k in range(1, 33)] + [f"E{k:02d}" for k in range(1, 10)]
    for e in range(n_ep):
        t = t0 + dt.timedelta(seconds=e * step + ((0.1234565 if abs(step) >= 1 else 0.0012345)
                                                   if e % 7 == 3 else 0.0))
        use = sorted(rng.choice(len(sats), n_sat - (e % 3), replace=False))
        sl = "".join(sats[j] for j in use)
        head = (f" {t.year % 100:02d} {t.month:2d} {t.day:2d} {t.hour:2d} {t.minute:2d}"
                f"{t.second + t.microsecond / 1e6:11.7f}  {e % 2:1d}{len(use):3d}{sl[:36]:<36s}")
        if clock:
            head += f"{rng.normal() * 1e-4:12.9f}"
        ep = [head] + [" " * 32 + sl[k:k + 36] for k in range(36, len(sl), 36)]
        for _ in use:
            vals = [_o(None) if rng.random() < 0.1 else
                    _o(rng.normal() * 1e7, lli=str(rng.integers(0, 8)) if rng.random() < 0.2 else " ",
                       ssi=str(rng.integers(1, 10)))
                    for _ in types]
            ep += ["".join(vals[k:k + 5]) for k in range(0, len(vals), 5)]
        if extra is not None:
            extra(e, ep)
        lines += ep
        if e % 11 == 5:
            lines.append("")
    return "\n".join(lines) + "\n"


def _both(path):
    """([fast-path result, careful result], whether the fast path took the file); a
    result is (ObsData or the FormatError text, warning texts)."""
    import warnings

    import deepnav.gnss.rinex_obs as R
    out, took = [], []
    orig = R._fast_body_v2
    for fast in (True, False):
        R._fast_body_v2 = (lambda *a: took.append(orig(*a)) or took[-1]) if fast else (lambda *a: False)
        try:
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                try:
                    r = read_rinex_obs(path)
                except FormatError as exc:
                    r = str(exc)
            out.append((r, [str(m.message) for m in w]))
        finally:
            R._fast_body_v2 = orig
    return out, bool(took and took[0])


def _assert_same(a, b):
    (ra, wa), (rb, wb) = a, b
    assert wa == wb
    if isinstance(ra, str) or isinstance(rb, str):
        assert ra == rb
        return
    for f in ("week", "sow", "flag", "rx_clock_s"):
        x, y = getattr(ra, f), getattr(rb, f)
        assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=True), f
    assert ra.sats == rb.sats and ra.obs_types == rb.obs_types and ra.time_system == rb.time_system
    for d in ("obs", "lli", "ssi"):
        A, B = getattr(ra, d), getattr(rb, d)
        assert A.keys() == B.keys()
        for k in A:
            assert A[k].dtype == B[k].dtype and np.array_equal(A[k], B[k], equal_nan=True), (d, k)


def _event(flag, n_lines):
    """After epoch 4: an event of ``n_lines`` header records (flags 2-5), or (flag 6) a
    cycle-slip record of ``n_lines`` satellites laid out as an epoch (two record lines each
    for the 8 default types)."""
    def f(e, ep):
        if e != 4:
            return
        if flag == 6:
            sl = "".join(f"G{k:02d}" for k in range(1, n_lines + 1))
            ep.append(f" 10  7  1 23 52  0.0000000  6{n_lines:3d}{sl}")
            ep += [_o(1.0) * 5, _o(1.0) * 3] * n_lines
        else:
            ep.append(f"{'':26s}  {flag:1d}{n_lines:3d}")
            ep += [_h("an event record", "COMMENT")] * n_lines
    return f


def _damage(kind):
    def f(e, ep):
        if e != 6:
            return
        h = ep[0]
        ep[0] = {"flag7": h[:28] + "7" + h[29:], "blank_sat": h[:32] + "   " + h[35:],
                 "second61": h[:15] + " 61.0000000" + h[26:], "month13": h[:3] + " 13" + h[6:],
                 "sat_count": h[:29] + f"{int(h[29:32]) + 1:3d}" + h[32:]}.get(kind, h)
        if kind == "bad_value":
            ep[-1] = "  12345x78.123  " + ep[-1][16:]
    return f


@pytest.mark.parametrize("case,fast", [
    (dict(), True), (dict(types=("C1", "D1", "S1")), True), (dict(n_sat=9, clock=False), True),
    (dict(n_sat=30), True), (dict(tsys="GAL"), True), (dict(tsys="BDT"), True),
    (dict(extra=_event(4, 2)), True), (dict(extra=_event(6, 3)), True), (dict(extra=_event(3, 0)), True),
    (dict(step=0.05, n_ep=60), True), (dict(sec0=59.5, step=0.5), True),
    (dict(tsys="GLO"), False), (dict(tsys="UTC"), False), (dict(first_late=True), False),
    (dict(step=0.0, n_ep=3), False), (dict(step=-30.0, n_ep=3), False),
    (dict(extra=_damage("flag7")), False), (dict(extra=_damage("blank_sat")), False),
    (dict(extra=_damage("second61")), False), (dict(extra=_damage("month13")), False),
    (dict(extra=_damage("sat_count")), False), (dict(extra=_damage("bad_value")), True),
])
def test_fast_v2_body_equals_the_careful_parser(tmp_path, case, fast):
    """The one-pass RINEX 2 body reader (``_fast_body_v2``) gives the careful parser's
    arrays bit for bit on regular files (continuation lines, two record lines, clocks,
    GPS/GAL/BDT tags, events, sub-second steps, 60.x s), and hands anything else (UTC
    or GLONASS tags, an undefined flag, a blank satellite, second 61, month 13, a wrong
    satellite count, a repeated or earlier epoch, an epoch before TIME OF FIRST OBS) to
    the careful parser: the same result, warning or error. A bad observation value is
    found by the common value parser after either body reader, with the same message."""
    p = tmp_path / "syn.10o"
    p.write_text(_syn2(**case))
    res, took = _both(p)
    _assert_same(*res)
    assert took == fast


def test_fast_v2_station_file():
    """The real station file (teqc, an event record at the end) takes the fast path."""
    res, took = _both(need(STATION / "07590920.05o"))
    _assert_same(*res)
    assert took
