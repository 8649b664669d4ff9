"""Multi-GNSS and dual-frequency SPP.

* station 0759 (C1 + P2): the ionosphere-free solution beside the Klobuchar one, and
  against RTKLIB's own ionosphere-free single-point solution of the same file;
* group delays of every signal against the ICD relations (GPS TGD cancels in L1/L2,
  Galileo I/NAV E1/E5a clock = F/NAV clock, BeiDou B3I needs none);
* the BeiDou Klobuchar model in closed form (night floor, zenith at 14:00 local);
* a simulated GPS + BeiDou (MEO, IGSO, GEO) day with inter-system biases and a
  dual-frequency ionosphere no broadcast model describes: per-system clocks recover
  the biases, the ionosphere-free solution is unbiased and consistent with its
  covariance, and without a model the single-frequency solution says so and carries
  the inflated sigma;
* the multi-GNSS day 2023-03-14: Galileo broadcast clocks against the CODE clocks like
  with like (E1/E5a reference, relativistic term removed), the GST-GPST offset
  against the broadcast GGTO (BeiDou: the CODE products of that day hold no BeiDou,
  and there are no observation files for that day, so no SPP there);
* the u-blox log: GPS / Galileo / BeiDou / multi-GNSS, single and dual frequency,
  against the receiver's NAV-PVT.
"""
from __future__ import annotations

import datetime as dt
import math
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from deepnav.constants import C_LIGHT, DEG, F_B1I, F_L1, F_L2
from deepnav.earth import dcm_en_enu, ecef_to_geodetic
from deepnav.gnss import atmosphere as atm
from deepnav.gnss import spp_signals as sig
from deepnav.gnss.spp import SppConfig, solve_spp_obs
from deepnav.time import GpsTime

ROOT = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
STATION = DATA / "station-0759-2005-04-02"
MGX = DATA / "rinex-nav-examples" / "multi-gnss-2023-03-14"
UBX = DATA / "ubx-2025-08-28" / "gnss_1730.ubx"
R_REF = np.array([-3976219.5082, 3382372.5671, 3652512.9849])


def need(path: Path) -> Path:
    if not path.exists():
        pytest.skip(f"shared real data not available: {path}")
    return path


def _enu(r, ref=R_REF):
    lat, lon, _ = ecef_to_geodetic(ref)
    return (r - ref) @ dcm_en_enu(lat, lon)


def _rms3(e):
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))


def _nav(path):
    from deepnav.gnss.rinex_nav import read_rinex_nav
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_rinex_nav(path)


# ----------------------------------------------------------------------- station 0759
def _rtklib_iflc(tmp_path):
    p = pytest.importorskip("pyrtklib")
    popt = p.prcopt_default
    popt.mode, popt.navsys, popt.ionoopt, popt.tropopt = p.PMODE_SINGLE, p.SYS_GPS, p.IONOOPT_IFLC, 1
    popt.nf = 2
    popt.elmin = 10.0 * DEG
    sopt = p.solopt_default
    out = tmp_path / "rtk_if.pos"
    ret = p.postpos(p.gtime_t(), p.gtime_t(), 0.0, 0.0, popt, sopt, p.filopt_t(),
                    [str(STATION / "07590920.05o"), str(STATION / "07590920.05n")], 2,
                    p.Arr1Dchar(str(out)), "", "")
    assert ret == 0
    from deepnav.io.reference import read_rtklib_pos
    return read_rtklib_pos(out)


def test_station_ionosphere_free_beside_klobuchar_and_rtklib(tmp_path):
    from deepnav.gnss.rinex_obs import read_rinex_obs
    obs = read_rinex_obs(need(STATION / "07590920.05o"))
    nav = _nav(STATION / "07590920.05n")
    kl = solve_spp_obs(obs, nav, SppConfig())
    iff = solve_spp_obs(obs, nav, SppConfig(iono_free=True))
    assert kl.valid.all() and iff.valid.all()
    n = iff.meta["signals"]["G"]
    assert n["dual"] == 924 and n["single"] == 24          # P2 missing on 24 low cells
    e_kl, e_if = _enu(kl.r_e), _enu(iff.r_e)
    r_kl, r_if = _rms3(e_kl), _rms3(e_if)
    print(f"\n0759: Klobuchar 3-D rms {r_kl:.2f} m, ionosphere-free {r_if:.2f} m, "
          f"mean ENU {e_if.mean(0).round(2)}")
    assert r_kl < 1.0                                      # measured 0.93 m
    # Measured 3.38 m (mean up +2.6 m): NOT within the 2.0 m hoped for. RTKLIB's own
    # ionosphere-free SPP of this file gives 3.05 m (mean up +2.2 m), checked below:
    # the C1/P2 pair of this receiver (C/A code, no P1-C1 correction available, noisy
    # semi-codeless P2 at low elevation, x3 amplification) limits both programs.
    assert r_if < 4.0
    # noise amplification of the combination: post-fit residual scatter ~3x the L1 one
    # (per-satellite scatter about its mean, high satellites, all epochs dual)
    hi = ("G11", "G20", "G24", "G28")
    s_kl = np.mean(np.nanstd(kl.residual_m[:, [kl.sats.index(s) for s in hi]], axis=0))
    s_if = np.mean(np.nanstd(iff.residual_m[:, [iff.sats.index(s) for s in hi]], axis=0))
    print(f"residual scatter L1 {s_kl:.2f} m, ionosphere-free {s_if:.2f} m")
    assert 1.5 < s_if / s_kl < 4.0
    # the TGD cancels in the L1/L2 combination: only the 24 single-frequency cells move
    no_tgd = solve_spp_obs(obs, nav, SppConfig(iono_free=True, use_tgd=False))
    p2ok = np.isfinite(obs.obs["P2"][:, [obs.sats.index(s) for s in iff.sats]])
    all_dual = np.all(p2ok | ~iff.used, axis=1)
    assert all_dual.sum() > 50
    assert np.max(np.linalg.norm(no_tgd.r_e - iff.r_e, axis=1)[all_dual]) < 1e-6
    # the same job as RTKLIB (PMODE_SINGLE, IONOOPT_IFLC, Saastamoinen, 10 deg)
    rtk = _rtklib_iflc(tmp_path)
    assert len(rtk.t) == 120
    d = _enu(iff.r_e) - _enu(rtk.r_e)
    r_rtk = _rms3(_enu(rtk.r_e))
    print(f"RTKLIB ionosphere-free 3-D rms {r_rtk:.2f} m; deepnav - RTKLIB rms {_rms3(d):.2f} m")
    assert abs(r_if - r_rtk) < 1.0 and 2.0 < r_rtk < 4.5
    assert _rms3(d) < 2.0                                  # measured 1.35 m (weights differ)
    assert np.linalg.norm(np.mean(d, axis=0)) < 1.0


# ----------------------------------------------------------------------- group delays
def _one_record_nav(system, nav_type, tgd, tgd2, prn=1):
    from deepnav.gnss.ephemeris import NavigationData
    rec = dict(system=system, nav_type=nav_type, prn=prn, toe_week=2253, toe_sow=172800.0,
               toe_sys=172800.0, toc_week=2253, toc_sow=172800.0, sqrt_a=5440.6, e=0.001,
               i0=0.97, omega0=1.0, omega=0.5, m0=0.1, delta_n=0.0, omega_dot=0.0, idot=0.0,
               cuc=0.0, cus=0.0, crc=0.0, crs=0.0, cic=0.0, cis=0.0, af0=0.0, af1=0.0, af2=0.0,
               tgd=tgd, tgd2=tgd2, fit_interval_s=14400.0)
    return NavigationData.from_records([rec])


def _if_clock_shift(system, b1, b2, nav):
    """a1 g1 - a2 g2 (s): what the ionosphere-free clock subtracts."""
    i1, i2 = sig.signal_id(system, b1), sig.signal_id(system, b2)
    f1, f2 = sig.FREQ[i1], sig.FREQ[i2]
    a1, a2 = f1 * f1 / (f1 * f1 - f2 * f2), f2 * f2 / (f1 * f1 - f2 * f2)
    g1 = sig.group_delay_s(np.array([i1]), nav, np.array([0]))[0]
    g2 = sig.group_delay_s(np.array([i2]), nav, np.array([0]))[0]
    return a1 * g1 - a2 * g2, g1, g2


def test_group_delays_follow_the_icds():
    tgd = -7.0e-9
    g = _one_record_nav("G", "LNAV", tgd, np.nan)
    shift, g1, g2 = _if_clock_shift("G", "L1", "L2", g)
    assert g1 == tgd and g2 == pytest.approx((F_L1 / F_L2) ** 2 * tgd, rel=1e-12)
    assert abs(shift) < 1e-20                    # LNAV clock = P1/P2 ionosphere-free clock
    assert abs(_if_clock_shift("G", "L1", "L5", g)[0]) < 1e-20
    # Galileo: I/NAV clock refers to E1/E5b; its E1/E5a ionosphere-free clock is the
    # F/NAV clock  dt_b - BGD_b + BGD_a;  an F/NAV record needs no shift
    bgd_b, bgd_a = 3.0e-9, -2.0e-9
    inav = _one_record_nav("E", "INAV", bgd_b, bgd_a)
    assert _if_clock_shift("E", "E1", "E5a", inav)[0] == pytest.approx(bgd_b - bgd_a, abs=1e-20)
    assert abs(_if_clock_shift("E", "E1", "E5b", inav)[0]) < 1e-20
    fnav = _one_record_nav("E", "FNAV", bgd_a, np.nan)
    assert abs(_if_clock_shift("E", "E1", "E5a", fnav)[0]) < 1e-20
    assert np.isnan(_if_clock_shift("E", "E1", "E5b", fnav)[0])     # not broadcast in F/NAV
    # BeiDou D1: the clock refers to B3I: B1I - TGD1, B2I - TGD2, B3I nothing
    t1, t2 = 5.0e-9, -3.0e-9
    bds = _one_record_nav("C", "D1", t1, t2, prn=21)
    shift, g1, g2 = _if_clock_shift("C", "B1I", "B3I", bds)
    assert (g1, g2) == (t1, 0.0)
    f1, f3 = F_B1I, 1268.52e6
    assert shift == pytest.approx(f1 * f1 / (f1 * f1 - f3 * f3) * t1, rel=1e-12)
    assert sig.group_delay_s(np.array([sig.signal_id("C", "B2I")]), bds, np.array([0]))[0] == t2
    assert np.isnan(sig.group_delay_s(np.array([sig.signal_id("C", "B1C")]), bds,
                                      np.array([0]))[0])


def test_bds_klobuchar_closed_forms():
    alpha = np.array([2.0e-8, 1.0e-8, 0.0, 0.0])
    beta = np.array([90000.0, 0.0, 0.0, 0.0])
    lat, lon = 0.7, 2.0
    # zenith: psi = 0, pierce point = user; local time t = t_E + 43200 lon/pi
    t_e_for = lambda tl: (tl - 43200.0 * lon / math.pi) % 86400.0   # noqa: E731
    night = atm.bds_klobuchar_delay_s(alpha, beta, lat, lon, 0.0, math.pi / 2, t_e_for(2 * 3600))
    assert night == pytest.approx(5e-9, rel=1e-12)
    noon = atm.bds_klobuchar_delay_s(alpha, beta, lat, lon, 0.0, math.pi / 2, t_e_for(50400.0))
    x = lat / math.pi
    assert noon == pytest.approx(5e-9 + alpha[0] + alpha[1] * x, rel=1e-9)
    # slant: the obliquity of the 375 km shell
    el = 20 * DEG
    s = atm.bds_klobuchar_delay_s(alpha, beta, lat, lon, 0.0, el, t_e_for(2 * 3600))
    k = 6378.0 / (6378.0 + 375.0) * math.cos(el)
    assert s == pytest.approx(5e-9 / math.sqrt(1 - k * k), rel=1e-12)
    assert float(atm.iono_obliquity(el)) == pytest.approx(1 / math.sqrt(1 - k * k), rel=1e-12)


# ----------------------------------------------------------------------- simulation
ISB = {"C": -20.0}


@pytest.fixture(scope="module")
def sim_gc():
    from deepnav.frames import LaunchFrame
    from deepnav.gnss.constellation import default_constellation
    from deepnav.gnss.observables import GnssErrorConfig, ReceiverTrack, simulate_observables
    from deepnav.gnss.rinex_obs import ObsData
    from deepnav.gnss.rxclock import ReceiverClockConfig
    from deepnav.gnss.spp import epochs_from_table
    from deepnav.gnss.visibility import VisibilityConfig
    t0 = GpsTime.from_datetime(dt.datetime(2024, 3, 1, 3, 0, 0))
    nav = default_constellation(t0.week, t0.sow, systems="GC")
    lat, lon, h = ecef_to_geodetic(R_REF)
    frame = LaunchFrame(float(lat), float(lon), float(h), 0.0)
    t = np.arange(0.0, 400.0, 1.0)
    track = ReceiverTrack.static_ecef(frame, t, R_REF)
    sig1 = 0.5
    cfg = GnssErrorConfig(iono=False, tropo=True, white_noise=False, multipath=False,
                          clock=ReceiverClockConfig(bias0_s=1e-4, drift0=1e-9))
    tb = simulate_observables(track, nav, t0, cfg, np.random.default_rng(7), rate_hz=1.0,
                              sats=nav.satellites(), vis=VisibilityConfig(el_mask=10 * DEG))
    week0, sow, sats, pr, prr, k = epochs_from_table(tb)
    E, S = pr.shape
    el = np.full((E, S), np.nan)
    col = {s: i for i, s in enumerate(sats)}
    ks = np.unique(np.asarray(tb["k"]), return_inverse=True)[1]
    el[ks, [col[s] for s in np.asarray(tb["sat"]).tolist()]] = tb["el_rad"]
    # an ionosphere no broadcast model describes: 6 m vertical at L1, thin-shell slant
    i_l1 = 6.0 * atm.iono_obliquity(el)
    rng = np.random.default_rng(8)
    obs = {}
    sysv = np.array([s[0] for s in sats])
    for code, system, f in (("C1C", "G", F_L1), ("C2W", "G", F_L2), ("C2I", "C", F_B1I),
                            ("C6I", "C", 1268.52e6)):
        # independent white code noise on each signal
        a = pr + i_l1 * (F_L1 / f) ** 2 + ISB.get(system, 0.0) + rng.normal(size=pr.shape) * sig1
        obs[code] = np.where((sysv == system)[None, :], a, np.nan)
    codes = tuple(obs)
    od = ObsData(3.04, "SIM", R_REF, 1.0, {"G": ("C1C", "C2W"), "C": ("C2I", "C6I")}, "GPS",
                 np.full(E, week0), sow, np.zeros(E, np.int64), np.full(E, np.nan), tuple(sats),
                 obs, {c: np.full((E, S), -1, np.int8) for c in codes},
                 {c: np.full((E, S), -1, np.int8) for c in codes})
    geo = [s for s in sats if s[0] == "C" and int(s[1:]) in (1, 2, 3, 4, 5)]
    return od, nav, sig1, geo


def _cfg(sig1, **kw):
    return SppConfig(systems="GC", sigma_a_m=sig1, sigma_b_m=0.0, sigma_eph_m=0.0, iono_k=0.0,
                     tropo_k=0.0, el_mask=10 * DEG, sigma_cn0_m=0.0, **kw)


def _nees(err, cov):
    return np.einsum("ni,nij,nj->n", err, np.linalg.inv(cov), err)


def test_sim_gps_beidou_per_system_clocks_and_ionosphere_free(sim_gc):
    od, nav, sig1, geo = sim_gc
    assert geo, "the nominal BeiDou constellation has GEO satellites"
    sol = solve_spp_obs(od, nav, _cfg(sig1, iono_free=True))
    assert sol.valid.all()
    assert set(sol.meta["iono"]) == {"G", "C"}
    assert all(v["single"] == 0 for v in sol.meta["signals"].values())
    assert all(sol.used[:, sol.sats.index(g)].mean() > 0.9 for g in geo if
               np.isfinite(sol.el[:, sol.sats.index(g)]).all())
    err = sol.r_e - R_REF
    # ionosphere removed exactly: no bias, errors consistent with the covariance
    assert np.linalg.norm(err.mean(0)) < 0.5
    nees = _nees(err, sol.cov_x[:, :3, :3])
    assert 2.5 < np.mean(nees) < 3.5                   # chi2(3) mean over 400 epochs
    # inter-system bias recovered by the per-system clocks
    isb = sol.clk_sys_m["C"] - sol.clk_sys_m["G"]
    assert abs(np.mean(isb) - ISB["C"]) < 0.5
    assert np.all(sol.ref_sys == "G") and np.allclose(sol.clk_m, sol.clk_sys_m["G"])


def test_sim_single_frequency_without_a_model_is_declared_and_inflated(sim_gc):
    od, nav, sig1, _ = sim_gc
    sol = solve_spp_obs(od, nav, _cfg(sig1, iono_free=False))
    assert sol.valid.all()
    assert all(v.startswith("NO MODEL") for v in sol.meta["iono"].values())
    err = sol.r_e - R_REF
    assert np.linalg.norm(err.mean(0)) > 2.0           # the ionosphere biases the solution
    # ... and the covariance carries it (a stated 5 m zenith sigma): the NEES stays
    # modest where the uninflated covariance would be wildly optimistic
    nees = _nees(err, sol.cov_x[:, :3, :3])
    plain = solve_spp_obs(od, nav, _cfg(sig1, iono_free=False, iono_sigma_zenith_m=0.0))
    nees0 = _nees(plain.r_e - R_REF, plain.cov_x[:, :3, :3])
    assert np.mean(nees) < 3.0 and np.mean(nees0) > 30.0
    # with the right model the single-frequency solution would be unbiased: here the
    # broadcast-free nominal constellation has none, which the summary says


# ----------------------------------------------------------------------- 2023-03-14
def test_galileo_broadcast_clocks_vs_code_like_with_like():
    from deepnav.gnss.clock_file import read_clock_file
    clk = read_clock_file(need(MGX / "COD0OPSRAP_20230730000_01D_30S_CLK.CLK"))
    t = np.array([172800.0])
    e1, e5a = sig.signal_id("E", "E1"), sig.signal_id("E", "E5a")
    f1, f2 = sig.FREQ[e1], sig.FREQ[e5a]
    a1, a2 = f1 * f1 / (f1 * f1 - f2 * f2), f2 * f2 / (f1 * f1 - f2 * f2)
    for name in ("BRDM00DLR_S_20230730000_01D_MN.rnx", "BRDC00WRD_S_20230730000_01D_MN.rnx"):
        nav = _nav(MGX / name)
        for kind in ("INAV", "FNAV"):
            n2 = nav.subset((nav.system != "E") | (nav.nav_type == kind))
            d = {}
            for sat in ("E01", "E02", "G01", "G02"):
                st = n2.sat_state(sat, 2253, t)
                if not st.valid[0]:
                    continue
                c = st.clk_s
                if sat[0] == "E":      # E1/E5a reference, as the CODE clocks
                    g1 = sig.group_delay_s(np.array([e1]), n2, st.record)
                    g2 = sig.group_delay_s(np.array([e5a]), n2, st.record)
                    c = c - (a1 * g1 - a2 * g2)
                rel = -2.0 * np.sum(st.pos_e * st.vel_e, 1) / C_LIGHT ** 2   # CODE excludes it
                d[sat] = float((c - rel - clk.interpolate(sat, 2253, t)[0])[0] * C_LIGHT)
            if "E01" not in d:
                continue
            # between satellites (datum-free): broadcast vs precise within 0.3 m
            assert abs(d["E01"] - d["E02"]) < 0.3, (name, kind, d)
            # the Galileo datum offset minus the GPS one is GPST - GST: the broadcast GGTO
            # (GAGP, 8.35 ns) says -2.50 m; measured -1.84 m (I/NAV), -1.59 m (F/NAV)
            gagp = nav.time_corr.get("GAGP") or _nav(MGX / "BRDM00DLR_S_20230730000_01D_MN.rnx").time_corr["GAGP"]
            off = 0.5 * (d["E01"] + d["E02"]) - 0.5 * (d["G01"] + d["G02"])
            assert abs(off + C_LIGHT * gagp[0]) < 1.2, (name, kind, off)


def test_multi_gnss_day_has_no_beidou_precise_orbit_and_no_observations():
    from deepnav.gnss.sp3 import read_sp3
    sp3 = read_sp3(need(MGX / "COD0OPSRAP_20230730000_01D_05M_ORB.SP3"))
    assert not any(s.startswith("C") for s in sp3.sats)    # BeiDou cannot be checked here
    assert not list(MGX.glob("*O.rnx")) and not list(MGX.glob("*.??o"))


# ----------------------------------------------------------------------- u-blox
@pytest.fixture(scope="module")
def ubx_log():
    need(UBX)
    ubx = pytest.importorskip("deepnav.gnss.ubx")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ubx.read_ubx(UBX)


def test_ubx_multi_gnss_spp_against_nav_pvt(ubx_log):
    from deepnav.cli.spp_run import _vs_pvt
    res = {}
    for systems in ("G", "E", "C", "GEC"):
        for dual in (False, True):
            s = solve_spp_obs(ubx_log.obs, ubx_log.nav, SppConfig(systems=systems,
                              iono_free=dual), std=ubx_log.std)
            assert s.valid.all()
            res[systems, dual] = (s, _vs_pvt(s, ubx_log.pvt))
    for k, (s, v) in res.items():
        print(f"{k}: n {np.median(s.n_used):.0f} rms3d {v['rms3d_m']:.2f} h {v['rms_h_m']:.2f} "
              f"v {v['rms_v_m']:.2f} mean {np.round(v['mean_enu_m'], 2)} scatter h "
              f"{v['std_h_m']:.2f} v {v['std_v_m']:.2f}")
    # NAV-PVT is an RTK fix (carrier solution float/fixed, 1.4 cm claimed) whose datum
    # sits ~(6.5, 4.3, -4.8) m from every broadcast-only solution: GPS, Galileo and
    # BeiDou alone, each with its own ephemerides, find the same offset within ~1 m
    m = {k[0]: np.array(v["mean_enu_m"]) for k, (s, v) in res.items() if not k[1]}
    for k in ("G", "E", "C"):
        assert np.linalg.norm(m[k][:2] - m["GEC"][:2]) < 1.2, (k, m[k], m["GEC"])
    assert 5.0 < np.linalg.norm(m["GEC"][:2]) < 11.0
    # scatter about that offset: multi-GNSS single frequency is the best (0.67 m h)
    v = res["GEC", False][1]
    assert v["std_h_m"] < 1.0 and v["std_v_m"] < 2.5
    assert v["std_h_m"] < res["G", False][1]["std_h_m"]        # 4 GPS ephemerides only
    assert np.median(res["GEC", False][0].n_used) >= 15
    s = res["GEC", False][0]
    # Doppler velocity against NAV-PVT's (no datum issue for a velocity): 0.30 m/s rms
    # with the receiver's Doppler sigmas in the weights (0.51 m/s, NEES 48 without)
    dv = s.v_e - ubx_log.pvt["v_e"]
    nees_v = np.einsum("ni,nij,nj->n", dv, np.linalg.inv(s.cov_v[:, :3, :3]), dv)
    assert np.sqrt(np.mean(np.sum(dv * dv, 1))) < 0.45 and np.mean(nees_v) < 15.0
    # the receiver's own per-system clocks: BeiDou differs from GPS by the BDT offset
    # residual and hardware delays, a few metres, not 14 s
    assert np.nanmax(np.abs(s.clk_sys_m["C"] - s.clk_sys_m["G"])) < 50.0


def test_cli_spp_on_ubx(tmp_path, ubx_log):
    from typer.testing import CliRunner

    from deepnav.cli.spp import app
    out = tmp_path / "u"
    r = CliRunner().invoke(app, [str(UBX), "-o", str(out), "--no-plots"])
    assert r.exit_code == 0, r.output
    assert "vs receiver NAV-PVT (536 epochs)" in r.output
    assert "ionosphere C:" in r.output and "ionosphere E:" in r.output
    from deepnav.io.reference import read_rtklib_pos
    pos = read_rtklib_pos(out / "spp.pos")
    assert len(pos.t) == 536 and np.isfinite(pos.v_n).all()
    assert sorted(p.name for p in out.iterdir() if p.name != ".deepnav-output") == ["residuals.csv", "spp.parquet", "spp.pos"]
