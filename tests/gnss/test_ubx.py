"""UBX reader on the real u-blox log (../shared/data/ubx-2025-08-28/gnss_1730.ubx).

Independent references: RTKLIB 2.4.3 b34's own UBX decoder (PyPI pyrtklib) for the
observations and ephemerides it decodes; pyubx2's full field parse for the payload
layouts; the receiver's RTK-fixed NAV-PVT position for the decoded orbits of all
three systems (pseudorange residuals at a known position)."""
from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import C_LIGHT, F_L1, F_L2, F_L5, OMEGA_E
from deepnav.gnss.errors import FormatError
from deepnav.gnss.ubx import SIGNALS, read_ubx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _rtklib_ubx import rtklib_decode  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
UBX = DATA / "ubx-2025-08-28" / "gnss_1730.ubx"


def _need():
    if not UBX.exists():
        pytest.skip(f"real test data not available: {UBX}")
    return UBX


@pytest.fixture(scope="module")
def log():
    return read_ubx(_need())


@pytest.fixture(scope="module")
def rtk():
    _need()
    pytest.importorskip("pyrtklib")
    return rtklib_decode(str(UBX))


# ------------------------------------------------------------------ content
def test_counts_and_signals(log):
    st = log.stats
    assert st["messages"] == {"RXM-RAWX": 536, "RXM-SFRBX": 2328, "NAV-PVT": 536}
    assert st["bad_checksum"] == 0 and st["non_ubx_bytes"] == 0
    assert st["truncated_tail_bytes"] == 0 and st["nmea"] == 2010
    o = log.obs
    assert o.n_epochs == 536 and o.time_system == "GPS"
    assert int(o.week[0]) == 2381
    assert o.sow[0] == pytest.approx(408639.748, abs=1e-3)          # 17:30:39.748 GPST
    assert o.sow[-1] - o.sow[0] == pytest.approx(133.75, abs=1e-3)  # 4 Hz, 134 s
    assert o.obs_types["G"] == ("C1C", "L1C", "D1C", "S1C", "C2L", "L2L", "D2L", "S2L",
                                "C5Q", "L5Q", "D5Q", "S5Q")
    assert o.obs_types["E"][::4] == ("C1C", "C5Q", "C6B")
    assert o.obs_types["C"][::4] == ("C1P", "C5P", "C6I")
    # the receiver's standard deviations in their u-blox encodings
    j = o.sat_index("G10")
    assert log.std["C5Q"][0, j] == pytest.approx(0.01 * 2 ** 3)      # prStd 3
    assert log.std["L5Q"][0, j] == pytest.approx(0.004 * 1)         # cpStd 1
    assert log.std["D5Q"][0, j] == pytest.approx(0.002 * 2 ** 5)     # doStd 5
    assert log.lock_ms["L5Q"][0, j] == 64500.0
    assert log.half_cycle["L5Q"][0, j] == 1


def test_layouts_equal_pyubx2_full_parse():
    """Every field of the numpy/struct layouts equals pyubx2's own parse (a sample
    of 1 in 8 RAWX and PVT messages, all fields, all measurements)."""
    from pyubx2 import UBX_PROTOCOL, UBXReader

    from deepnav.gnss import ubx as U
    _need()
    log = read_ubx(UBX)
    with open(UBX, "rb") as f:
        msgs = [m for _, m in UBXReader(f, protfilter=UBX_PROTOCOL, quitonerror=0,
                                        msgfilter=(0x0215, 0x0107))
                if m is not None]
    rawx = [m for m in msgs if m.identity == "RXM-RAWX"]
    pvt = [m for m in msgs if m.identity == "NAV-PVT"]
    checked = 0
    for e in range(0, len(rawx), 8):
        m = rawx[e]
        assert log.obs.week[e] == m.week and log.obs.sow[e] == m.rcvTow
        for k in range(1, m.numMeas + 1):
            g, sv, sg = (getattr(m, f"{n}_{k:02d}") for n in ("gnssId", "svId", "sigId"))
            sys_, code = SIGNALS[(g, sg)]
            num = sv - 100 if g == 1 else sv
            j = log.obs.sat_index(f"{sys_}{num:02d}")
            if getattr(m, f"prValid_{k:02d}"):
                assert log.obs.obs["C" + code][e, j] == getattr(m, f"prMes_{k:02d}")
            if getattr(m, f"cpValid_{k:02d}"):
                assert log.obs.obs["L" + code][e, j] == getattr(m, f"cpMes_{k:02d}")
            assert log.obs.obs["D" + code][e, j] == pytest.approx(getattr(m, f"doMes_{k:02d}"), rel=1e-7)
            assert log.obs.obs["S" + code][e, j] == getattr(m, f"cno_{k:02d}")
            assert log.lock_ms["L" + code][e, j] == getattr(m, f"locktime_{k:02d}")
            assert log.std["C" + code][e, j] == pytest.approx(0.01 * 2 ** getattr(m, f"prStd_{k:02d}"))
            assert log.std["L" + code][e, j] == pytest.approx(0.004 * getattr(m, f"cpStd_{k:02d}"))
            assert log.std["D" + code][e, j] == pytest.approx(0.002 * 2 ** getattr(m, f"doStd_{k:02d}"))
            assert log.half_cycle["L" + code][e, j] == getattr(m, f"halfCyc_{k:02d}")
            assert log.sub_half_cycle["L" + code][e, j] == getattr(m, f"subHalfCyc_{k:02d}")
            checked += 1
    assert checked > 4000
    pv = log.pvt
    for e in range(0, len(pvt), 8):
        m = pvt[e]
        assert pv["lat_rad"][e] == pytest.approx(math.radians(m.lat), abs=1e-12)
        assert pv["lon_rad"][e] == pytest.approx(math.radians(m.lon), abs=1e-12)
        assert pv["height_m"][e] == pytest.approx(m.height * 1e-3)
        assert (pv["fix_type"][e], pv["num_sv"][e], pv["carr_soln"][e]) == \
            (m.fixType, m.numSV, m.carrSoln)
        assert pv["h_acc_m"][e] == pytest.approx(m.hAcc * 1e-3)
    assert U._NAV_PVT.itemsize == 92 and U._RAWX_MEAS.itemsize == 32


def test_pvt_ecef_and_velocity(log):
    """NAV-PVT: ECEF from geodetic (closed-form check against earth.ecef_to_geodetic),
    and a handheld receiver: speeds below 3 m/s, position spread < 30 m."""
    from deepnav.earth import ecef_to_geodetic
    pv = log.pvt
    lat, lon, h = ecef_to_geodetic(pv["r_e"])
    np.testing.assert_allclose(lat, pv["lat_rad"], atol=1e-11)
    np.testing.assert_allclose(h, pv["height_m"], atol=1e-4)
    assert np.degrees(pv["lat_rad"][0]) == pytest.approx(40.097, abs=0.001)
    assert np.degrees(pv["lon_rad"][0]) == pytest.approx(-105.147, abs=0.001)
    assert np.all(np.linalg.norm(pv["v_e"], axis=1) < 3.0)
    assert np.ptp(pv["r_e"], axis=0).max() < 30.0
    assert np.all(pv["week"] == 2381)
    assert np.all(np.abs(pv["sow"] - log.obs.sow) < 0.01)     # same 4 Hz epochs


# ------------------------------------------------------------------ RTKLIB
def test_observations_equal_rtklib(log, rtk):
    """Pseudorange, phase, Doppler, C/N0 equal RTKLIB's exactly for every signal it
    decodes (GPS L1 C/A, L2 CL; Galileo E1 C; SBAS L1). RTKLIB zeroes a phase whose
    cpStdev index exceeds 5 (0.02 cycles); everywhere it does, ours carries that
    std. LLI bit 1 (half cycle unresolved) agrees everywhere; bit 0 (slip) except
    at a signal's first epoch, where RTKLIB's initial half-cycle state of 0 flags
    a slip when subHalfCyc = 1."""
    epochs, _ = rtk
    o = log.obs
    assert len(epochs) == o.n_epochs
    n = {"P": 0, "L": 0, "L0": 0, "D": 0}
    seen = set()
    for i, (w, s, cells) in enumerate(epochs):
        assert w == o.week[i] and s == pytest.approx(o.sow[i], abs=1e-6)  # gtime split
        for (sat, code), (P, L, D, snr, lli) in cells.items():
            j = o.sat_index(sat)
            if P != 0:
                assert o.obs["C" + code][i, j] == P
                n["P"] += 1
            else:
                assert np.isnan(o.obs["C" + code][i, j])
            if L != 0:
                assert o.obs["L" + code][i, j] == L
                n["L"] += 1
            elif np.isfinite(o.obs["L" + code][i, j]):
                assert log.std["L" + code][i, j] > 0.02
                n["L0"] += 1
            assert o.obs["D" + code][i, j] == D
            assert o.obs["S" + code][i, j] == snr
            n["D"] += 1
            ours = o.lli["L" + code][i, j]
            assert (ours & 2) == (lli & 2)
            if (sat, code) in seen:
                assert (ours & 1) == (lli & 1)
            seen.add((sat, code))
    assert n["P"] > 12000 and n["L"] > 8000
    codes = {c for _, _, cells in epochs for (_, c) in cells}
    assert codes == {"1C", "2L"}


def _int_code(v, lsb):
    return round(v / lsb)


def test_ephemerides_equal_rtklib(log, rtk):
    """Every ephemeris RTKLIB decodes (4 GPS, 8 BeiDou) is decoded identically: the
    same broadcast integers for every Keplerian, clock and group-delay field (values
    agree to 1e-15 relative; RTKLIB's P2_xx scale constants are 16-digit decimal
    literals, so the last bit can differ), the same toe/toc, IODE/IODC, health."""
    _, ephs = rtk
    nav = log.nav
    assert len(ephs) == 12
    pi = 3.1415926535898
    for e in ephs:
        sat = e["sat"]
        rows = [k for k in range(len(nav)) if f"{nav.system[k]}{nav.prn[k]:02d}" == sat
                and nav.iode[k] == e["iode"]]
        assert len(rows) == 1, sat
        k = rows[0]
        gps = sat[0] == "G"
        lsb = {  # (ours, RTKLIB, LSB) -- IS-GPS-200 / BDS-SIS-ICD scale factors
            "sqrtA": (nav.sqrt_a[k], math.sqrt(e["A"]), 2.0 ** -19),
            "e": (nav.e[k], e["e"], 2.0 ** -33),
            "i0": (nav.i0[k], e["i0"], 2.0 ** -31 * pi),
            "OMG0": (nav.omega0[k], e["OMG0"], 2.0 ** -31 * pi),
            "omg": (nav.omega[k], e["omg"], 2.0 ** -31 * pi),
            "M0": (nav.m0[k], e["M0"], 2.0 ** -31 * pi),
            "deln": (nav.delta_n[k], e["deln"], 2.0 ** -43 * pi),
            "OMGd": (nav.omega_dot[k], e["OMGd"], 2.0 ** -43 * pi),
            "idot": (nav.idot[k], e["idot"], 2.0 ** -43 * pi),
            "crc": (nav.crc[k], e["crc"], 2.0 ** (-5 if gps else -6)),
            "crs": (nav.crs[k], e["crs"], 2.0 ** (-5 if gps else -6)),
            "cuc": (nav.cuc[k], e["cuc"], 2.0 ** (-29 if gps else -31)),
            "cus": (nav.cus[k], e["cus"], 2.0 ** (-29 if gps else -31)),
            "cic": (nav.cic[k], e["cic"], 2.0 ** (-29 if gps else -31)),
            "cis": (nav.cis[k], e["cis"], 2.0 ** (-29 if gps else -31)),
            "f0": (nav.af0[k], e["f0"], 2.0 ** (-31 if gps else -33)),
            "f1": (nav.af1[k], e["f1"], 2.0 ** (-43 if gps else -50)),
            "f2": (nav.af2[k], e["f2"], 2.0 ** (-55 if gps else -66)),
            "tgd": (nav.tgd[k], e["tgd0"], 2.0 ** -31 if gps else 1e-10),
        }
        if not gps:
            lsb["tgd2"] = (nav.tgd2[k], e["tgd1"], 1e-10)
        for name, (ours, ref, q) in lsb.items():
            assert _int_code(ours, q) == _int_code(ref, q), (sat, name)
            assert ours == pytest.approx(ref, rel=1e-15, abs=1e-300), (sat, name)
        assert nav.toe_sys[k] == e["toes"]
        assert (nav.toe_week[k], nav.toe_sow[k]) == (e["toe"][0], pytest.approx(e["toe"][1]))
        assert (nav.toc_week[k], nav.toc_sow[k]) == (e["toc"][0], pytest.approx(e["toc"][1]))
        assert nav.iodc[k] == e["iodc"] and nav.health[k] == e["svh"]
    # ...and more than RTKLIB: Galileo I/NAV (it refuses word type 0 without time)
    got = {f"{s}{p:02d}" for s, p in zip(nav.system, nav.prn)}
    assert got - {e["sat"] for e in ephs} == {"E07", "E08", "E13", "E14", "E26", "E29", "E33"}


def test_signals_beyond_rtklib(log, rtk):
    """Signals RTKLIB drops that we read: GPS L5 Q, Galileo E5a Q and E6 B, all BeiDou
    (B1C pilot, B2a pilot, B3I)."""
    epochs, _ = rtk
    theirs = {(sat[0], c) for _, _, cells in epochs for (sat, c) in cells}
    ours = set()
    for s, codes in log.obs.obs_types.items():
        for c in codes[::4]:
            col = [j for j, sat in enumerate(log.obs.sats) if sat[0] == s]
            if np.isfinite(log.obs.obs[c][:, col]).any():
                ours.add((s, c[1:]))
    assert theirs < ours
    assert ours - theirs == {("G", "5Q"), ("E", "5Q"), ("E", "6B"),
                             ("C", "1P"), ("C", "5P"), ("C", "6I")}


# ------------------------------------------------------------------ orbits
def _residuals(log, sys_, codes, freqs, clock, iono=None):
    """Pseudorange residuals (E,S) m at the receiver's RTK-fixed NAV-PVT position:
    ``P - |r_s - r| - sagnac + c dt_s - T`` (ionosphere-free when two codes), minus
    the per-epoch median (a receiver clock per system)."""
    from deepnav.earth import ecef_to_geodetic
    from deepnav.gnss.atmosphere import tropo_delay_m
    o, nav, pv = log.obs, log.nav, log.pvt
    if len(codes) == 2:
        g = (freqs[0] / freqs[1]) ** 2
        pr = (g * o.obs[codes[0]] - o.obs[codes[1]]) / (g - 1.0)
    else:
        pr = o.obs[codes[0]]
    cols = [j for j, s in enumerate(o.sats) if s[0] == sys_]
    res = np.full((o.n_epochs, len(cols)), np.nan)
    lat, lon, h = ecef_to_geodetic(pv["r_e"])
    for q, j in enumerate(cols):
        p = pr[:, j]
        ok = np.isfinite(p)
        if not ok.any() or len(nav.records(o.sats[j])) == 0:
            continue
        t_tx = o.sow - p / C_LIGHT
        st = nav.sat_state(o.sats[j], int(o.week[0]), t_tx)
        if not st.valid.any():
            continue
        r_s = st.pos_e
        tau = p / C_LIGHT
        th = OMEGA_E * tau
        xs = r_s[:, 0] * np.cos(th) + r_s[:, 1] * np.sin(th)
        ys = -r_s[:, 0] * np.sin(th) + r_s[:, 1] * np.cos(th)
        r_rot = np.stack([xs, ys, r_s[:, 2]], axis=1)
        los = r_rot - pv["r_e"]
        rng = np.linalg.norm(los, axis=1)
        up = np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], 1)
        el = np.arcsin(np.sum(los * up, 1) / rng)
        dts = clock(st, nav)
        res[:, q] = p - rng + C_LIGHT * dts - tropo_delay_m(lat, h, el)
        if iono is not None:
            east = np.stack([-np.sin(lon), np.cos(lon), np.zeros_like(lon)], 1)
            north = np.cross(up, east)
            az = np.arctan2(np.sum(los * east, 1), np.sum(los * north, 1))
            res[:, q] -= iono(log, o.sats[j], el, az, lat, lon)
        res[el < math.radians(10), q] = np.nan
    res -= np.nanmedian(res, axis=1, keepdims=True)
    return res


F_B3I = 1268.52e6


def _bds_klobuchar_b3i(log, sat, el, az, lat, lon):
    from deepnav.constants import F_B1I
    from deepnav.gnss.atmosphere import bds_klobuchar_delay_s
    a, b = log.nav.iono["BDSA"], log.nav.iono["BDSB"]
    t_bdt = log.obs.sow - 14.0
    return C_LIGHT * bds_klobuchar_delay_s(a, b, lat, lon, az, el, t_bdt) * (F_B1I / F_B3I) ** 2


@pytest.mark.parametrize("sys_,codes,freqs,clock,iono,min_sats", [
    # GPS L1 C/A + L2C ionosphere-free; the LNAV clock refers to the L1/L2 P(Y) IF
    ("G", ("C1C", "C2L"), (F_L1, F_L2), lambda st, nav: st.clk_s, None, 4),
    # Galileo E1 C + E5a Q ionosphere-free; I/NAV clock (E1,E5b) -> (E1,E5a):
    # dt(E1,E5a) = dt(E1,E5b) - BGD(E1,E5b) + BGD(E1,E5a)   (OS SIS ICD 5.1.5)
    ("E", ("C1C", "C5Q"), (F_L1, F_L5),
     lambda st, nav: st.clk_s - st.tgd_s + nav.tgd2[st.record], None, 6),
    # BeiDou B3I, to which the D1 clock refers (no group delay), with the decoded
    # BeiDou Klobuchar (BDSA/BDSB) scaled from B1I to B3I
    ("C", ("C6I",), (F_B3I,), lambda st, nav: st.clk_s, _bds_klobuchar_b3i, 7),
])
def test_decoded_orbits_fit_pseudoranges(log, sys_, codes, freqs, clock, iono, min_sats):
    """The decoded ephemerides of each system, at the receiver's own RTK-fixed
    position (NAV-PVT carrSoln = 2, hAcc 1-2 cm), leave pseudorange residuals of a
    few metres once one clock per system and epoch is removed: an end-to-end check
    of the GPS, Galileo and BeiDou decoders (a misplaced field gives km-level
    residuals). Bounds: rms 6 m; per-satellite means: median 3.5 m, all but one
    7.5 m, one up to 12 m -- a handheld receiver in a backyard: the ionosphere-free
    combination triples code noise and multipath (~1-2 m); G23 keeps a -7 m mean in
    L1 and IF alike and C22 a -10 m mean on B3I, both with ephemerides RTKLIB decodes
    bit-identically, i.e. site/signal effects, not decoding ones. Measured: rms
    4.4 (G), 4.8 (E), 4.5 m (C)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = _residuals(log, sys_, codes, freqs, clock, iono)
    n_sats = np.sum(np.isfinite(res).any(axis=0))
    assert n_sats >= min_sats
    rms = np.sqrt(np.nanmean(res ** 2))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        bias = np.nanmean(res, axis=0)
    ab = np.sort(np.abs(bias[np.isfinite(bias)]))
    assert rms < 6.0, rms
    assert np.median(ab) < 3.5 and ab[-2] < 7.5 and ab[-1] < 12.0, bias


def test_gps_spp_near_receiver_fix(log):
    """GPS-only SPP (deepnav.gnss.spp) with the 4 decoded LNAV ephemerides lands
    within ~10 m (median) of the receiver's own fix. With 4 satellites there is no
    redundancy and no GPS ionosphere model in 134 s (subframe 4 page 18 comes every
    12.5 min), so the single-frequency ionosphere stays in the solution."""
    from deepnav.gnss.spp import SppConfig, solve_spp_obs
    sol = solve_spp_obs(log.obs, log.nav, SppConfig(systems="G"))
    d = np.linalg.norm(sol.r_e - log.pvt["r_e"], axis=1)
    assert np.all(sol.n_used == 4)
    assert np.median(d) < 15.0 and d.max() < 30.0


# ------------------------------------------------------------------ bad input
def test_not_ubx_is_one_error(tmp_path):
    p = tmp_path / "notes.ubx"
    p.write_bytes(b"this is a text file, not a u-blox log\n" * 20)
    with pytest.raises(FormatError) as ei:
        read_ubx(p)
    assert "notes.ubx" in str(ei.value) and "byte 0" in str(ei.value)


def test_fuzzed_bytes_are_one_error(tmp_path):
    rng = np.random.default_rng(7)
    p = tmp_path / "fuzz.ubx"
    p.write_bytes(rng.integers(0, 256, 200_000, dtype=np.uint8).tobytes())
    with pytest.raises(FormatError, match=r"fuzz\.ubx: byte \d+"):
        read_ubx(p)
    (tmp_path / "empty.ubx").write_bytes(b"")
    with pytest.raises(FormatError, match="empty.ubx"):
        read_ubx(tmp_path / "empty.ubx")


def test_truncated_and_damaged_messages_counted(tmp_path):
    data = _need().read_bytes()
    # truncated in the middle of the last RAWX: the tail is counted, 535 epochs remain
    last = data.rfind(b"\xb5\x62\x02\x15")
    p = tmp_path / "cut.ubx"
    p.write_bytes(data[:last + 300])
    lg = read_ubx(p)
    assert lg.stats["truncated_tail_bytes"] == 300 and lg.obs.n_epochs == 535
    # one flipped byte inside a RAWX payload: that message skipped, counted
    first = data.find(b"\xb5\x62\x02\x15")
    bad = bytearray(data)
    bad[first + 100] ^= 0x55
    p2 = tmp_path / "flip.ubx"
    p2.write_bytes(bytes(bad))
    lg2 = read_ubx(p2)
    assert lg2.stats["bad_checksum"] == 1 and lg2.obs.n_epochs == 535
    assert lg2.stats["first_bad_offset"] == first
    # a corrupted length field: resynchronised, only that message lost
    bad = bytearray(data)
    sf = data.find(b"\xb5\x62\x02\x13")
    bad[sf + 5] ^= 0x40
    p3 = tmp_path / "len.ubx"
    p3.write_bytes(bytes(bad))
    lg3 = read_ubx(p3)
    assert lg3.stats["messages"]["RXM-SFRBX"] == 2327
    assert lg3.stats["messages"]["RXM-RAWX"] == 536
    assert lg3.stats["bad_checksum"] >= 1
    # garbage between messages is skipped and counted
    p4 = tmp_path / "junk.ubx"
    p4.write_bytes(data[:first] + b"\x00\x01garbage" + data[first:])
    lg4 = read_ubx(p4)
    assert lg4.stats["non_ubx_bytes"] == 9 and lg4.obs.n_epochs == 536
    # a truncated file holding no complete frame is one error with the offset
    p5 = tmp_path / "stub.ubx"
    p5.write_bytes(data[first:first + 50])
    with pytest.raises(FormatError, match=r"stub\.ubx: byte 0"):
        read_ubx(p5)


def test_randomly_damaged_log_never_crashes(tmp_path):
    """300 random byte flips across the real log: it still reads, every damaged
    message is counted (not fatal), and every epoch kept is one of the originals."""
    data = bytearray(_need().read_bytes())
    ref = read_ubx(UBX)
    rng = np.random.default_rng(11)
    for pos in rng.integers(0, len(data), 300):
        data[pos] ^= int(rng.integers(1, 256))
    p = tmp_path / "damaged.ubx"
    p.write_bytes(bytes(data))
    lg = read_ubx(p)
    assert lg.stats["bad_checksum"] > 50
    assert 0 < lg.obs.n_epochs < ref.obs.n_epochs
    assert set(np.round(lg.obs.sow, 3)) <= set(np.round(ref.obs.sow, 3))
    n_ok = sum(lg.stats["messages"].values())
    assert n_ok + lg.stats["bad_checksum"] >= 0.95 * sum(ref.stats["messages"].values())
