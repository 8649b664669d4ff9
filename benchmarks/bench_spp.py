"""Benchmark: ``deepnav spp`` against RTKLIB's ``postpos`` (single-point mode) on a
24-hour, 30-s station file, same file, same machine, same run.

Run: .venv/bin/python benchmarks/bench_spp.py [--profile] [--keep DIR]

The observation file is made here (there is no 24-h observation file in the shared
data): a static receiver at the station-0759 header position observes the real GPS
broadcast ephemerides of 1 July 2010 (``orbits-2010-07-01/brdc1820.10n``) for
86400 s at 30 s, simulated by :func:`deepnav.gnss.observables.simulate_observables`
(Klobuchar ionosphere from the file header, Saastamoinen/Niell troposphere, receiver
clock, 0.5 m white code noise, 10 deg mask), and written as RINEX 2.11 (``C1``,
``D1``, ``S1``) into a temporary directory with the navigation file beside it.

Timed, interleaved, each the best of 5 runs:

1. RTKLIB 2.4.3 (PyPI ``pyrtklib``) ``postpos``: PMODE_SINGLE, GPS, broadcast
   ionosphere (Klobuchar), Saastamoinen, 10 deg mask; reads both files, writes .pos.
2. deepnav, the same work: ``read_rinex_obs`` + ``read_rinex_nav`` + ``solve_spp_obs``
   (Klobuchar, Saastamoinen + Niell, RAIM/FDE, DOPs, Doppler velocity) + ``write_pos``.
3. deepnav ``run_spp`` (the CLI's work without the two PNG plots: also Parquet and
   residuals.csv).

Reported: seconds, the ratio RTKLIB / deepnav (target >= 1: deepnav at least as
fast), and both solutions' 3-D rms error against the simulated truth, so the two
programs are seen to do the same job.
"""
from __future__ import annotations

import argparse
import datetime as dt
import math
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
NAV = DATA / "orbits-2010-07-01" / "brdc1820.10n"
R_STA = np.array([-3976219.5082, 3382372.5671, 3652512.9849])


def write_rinex2_obs(path: Path, week0: int, sow, sats, pr, dop, snr, approx) -> int:
    """Minimal RINEX 2.11 observation file (C1 D1 S1), GPS only. Returns epochs."""
    from deepnav.time import GpsTime
    lines = [
        f"{'     2.11           OBSERVATION DATA    G (GPS)':<60}RINEX VERSION / TYPE",
        f"{'bench_spp.py        deepnav':<60}PGM / RUN BY / DATE",
        f"{'SIM0':<60}MARKER NAME",
        f"{approx[0]:14.4f}{approx[1]:14.4f}{approx[2]:14.4f}{'':<18}APPROX POSITION XYZ",
        f"{'        0.0000        0.0000        0.0000':<60}ANTENNA: DELTA H/E/N",
        f"{'     1     1':<60}WAVELENGTH FACT L1/2",
        f"{'     3    C1    D1    S1':<60}# / TYPES OF OBSERV",
        f"{'    30.000':<60}INTERVAL",
    ]
    t = GpsTime(week0, float(sow[0])).to_datetime()
    lines.append(f"{t.year:6d}{t.month:6d}{t.day:6d}{t.hour:6d}{t.minute:6d}"
                 f"{t.second + t.microsecond / 1e6:13.7f}     GPS{'':<9}TIME OF FIRST OBS")
    lines.append(f"{'':<60}END OF HEADER")
    base = GpsTime(week0, 0.0).to_datetime()
    n = 0
    for e in range(len(sow)):
        m = np.flatnonzero(np.isfinite(pr[e]))
        if m.size == 0:
            continue
        us = int(round(sow[e] * 1e6))
        te = base + dt.timedelta(microseconds=us)
        sl = "".join(sats[j] for j in m)
        head = (f" {te.year % 100:02d} {te.month:2d} {te.day:2d} {te.hour:2d} {te.minute:2d}"
                f"{te.second + te.microsecond / 1e6:11.7f}  0{m.size:3d}")
        lines.append(head + sl[:36])
        for k in range(36, len(sl), 36):
            lines.append(" " * 32 + sl[k:k + 36])
        for j in m:      # a missing value is a blank field (RINEX), not 'nan'
            lines.append("".join(f"{v:14.3f}  " if np.isfinite(v) else " " * 16
                                 for v in (pr[e, j], dop[e, j], snr[e, j])))
        n += 1
    path.write_text("\n".join(lines) + "\n")
    return n


def make_day(tmp: Path):
    """Simulate the day and write it; returns (obs path, nav path, truth position)."""
    from deepnav.constants import C_LIGHT, DEG, F_L1
    from deepnav.earth import ecef_to_geodetic
    from deepnav.frames import LaunchFrame
    from deepnav.gnss.observables import GnssErrorConfig, ReceiverTrack, simulate_observables
    from deepnav.gnss.rinex_nav import read_rinex_nav
    from deepnav.gnss.rxclock import ReceiverClockConfig
    from deepnav.gnss.spp import epochs_from_table
    from deepnav.gnss.visibility import VisibilityConfig
    from deepnav.time import GpsTime
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        nav = read_rinex_nav(NAV)
    t0 = GpsTime.from_datetime(dt.datetime(2010, 7, 1, 0, 0, 0))
    lat, lon, h = ecef_to_geodetic(R_STA)
    frame = LaunchFrame(float(lat), float(lon), float(h), 0.0)
    t = np.arange(0.0, 86400.0, 30.0)
    track = ReceiverTrack.static_ecef(frame, t, R_STA)
    cfg = GnssErrorConfig(pr_sigma_m=0.5, prr_sigma_m_s=0.05, multipath=False,
                          clock=ReceiverClockConfig(bias0_s=1e-4, drift0=1e-9))
    tb = simulate_observables(track, nav, t0, cfg, np.random.default_rng(1), rate_hz=1.0 / 30.0,
                              vis=VisibilityConfig(el_mask=10 * DEG))
    week0, sow, sats, pr, prr, _ = epochs_from_table(tb)
    snr = np.full(pr.shape, np.nan)
    ks = np.unique(np.asarray(tb["k"]), return_inverse=True)[1]
    col = {s: i for i, s in enumerate(sats)}
    snr[ks, [col[s] for s in np.asarray(tb["sat"]).tolist()]] = tb["cn0_dbhz"]
    dop = -prr / (C_LIGHT / F_L1)
    obs = tmp / "sim01820.10o"
    n = write_rinex2_obs(obs, week0, sow, sats, pr, dop, snr, R_STA)
    navp = tmp / "brdc1820.10n"
    navp.write_bytes(NAV.read_bytes())
    return obs, navp, n, float(np.mean(np.isfinite(pr).sum(1)))


def run_rtklib(obs: Path, nav: Path, out: Path) -> None:
    import pyrtklib as p
    popt = p.prcopt_default
    popt.mode = p.PMODE_SINGLE
    popt.navsys = p.SYS_GPS
    popt.ionoopt = p.IONOOPT_BRDC
    popt.tropopt = 1                      # TROPOPT_SAAS
    popt.elmin = 10.0 * math.pi / 180.0
    sopt = p.solopt_default
    sopt.posf = 0                         # SOLF_LLH
    fopt = p.filopt_t()
    ts, te = p.gtime_t(), p.gtime_t()
    ret = p.postpos(ts, te, 0.0, 0.0, popt, sopt, fopt, [str(obs), str(nav)], 2,
                    p.Arr1Dchar(str(out)), "", "")
    if ret != 0:
        raise RuntimeError(f"postpos returned {ret}")


def run_deepnav(obs: Path, nav: Path, out: Path):
    from deepnav.gnss.rinex_nav import read_rinex_nav
    from deepnav.gnss.rinex_obs import read_rinex_obs
    from deepnav.gnss.spp import SppConfig, solve_spp_obs
    from deepnav.io.pos_writer import write_pos
    o = read_rinex_obs(obs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        n = read_rinex_nav(nav)
    sol = solve_spp_obs(o, n, SppConfig())
    write_pos(out, sol.week, sol.sow, sol.r_e, q=5, ns=sol.n_used, cov_e=sol.cov_x[:, :3, :3],
              v_e=sol.v_e, cov_v=sol.cov_v[:, :3, :3])
    return sol


def best_of(fn, k=3):
    ts = []
    for _ in range(k):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return min(ts)


def rms_vs(pos_path: Path) -> tuple[float, int]:
    from deepnav.io.reference import read_rtklib_pos
    r = read_rtklib_pos(pos_path)
    d = r.r_e - R_STA
    return float(np.sqrt(np.mean(np.sum(d * d, 1)))), len(d)


def main(argv=None) -> dict:
    warnings.simplefilter("ignore")       # the broadcast file has one bad record (screened)
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--keep", type=Path, default=None)
    a = ap.parse_args(argv)
    if not NAV.exists():
        print(f"skip: {NAV} absent")
        return {}
    with tempfile.TemporaryDirectory() as td:
        tmp = a.keep or Path(td)
        tmp.mkdir(parents=True, exist_ok=True)
        t = time.perf_counter()
        obs, nav, n_ep, n_sat = make_day(tmp)
        print(f"simulated {n_ep} epochs, {n_sat:.1f} satellites per epoch "
              f"({time.perf_counter() - t:.1f} s, {obs.stat().st_size / 1e6:.1f} MB)")
        if a.profile:
            import cProfile
            import pstats
            cProfile.runctx("run_deepnav(obs, nav, tmp / 'dn.pos')", globals(), locals(),
                            str(tmp / "prof"))
            pstats.Stats(str(tmp / "prof")).sort_stats("cumulative").print_stats(25)
        from deepnav.cli.spp import run_spp
        # interleaved, best of 5 each: load from other jobs hits both programs alike
        jobs = {"rtk": lambda: run_rtklib(obs, nav, tmp / "rtk.pos"),
                "dn": lambda: run_deepnav(obs, nav, tmp / "dn.pos"),
                "cli": lambda: run_spp(obs, nav, tmp / "cli", systems="G", freq="single",
                                       plots=False)}
        best = {k: np.inf for k in jobs}
        for _ in range(5):
            for k, fn in jobs.items():
                best[k] = min(best[k], best_of(fn, 1))
        t_rtk, t_dn, t_cli = best["rtk"], best["dn"], best["cli"]
        e_rtk, n_rtk = rms_vs(tmp / "rtk.pos")
        e_dn, n_dn = rms_vs(tmp / "dn.pos")
        res = {"epochs": n_ep, "sats_per_epoch": n_sat, "rtklib_s": t_rtk, "deepnav_s": t_dn,
               "deepnav_cli_s": t_cli, "ratio": t_rtk / t_dn, "ratio_cli": t_rtk / t_cli,
               "rtklib_rms3d_m": e_rtk, "deepnav_rms3d_m": e_dn}
        print(f"RTKLIB postpos (single)        {t_rtk:7.3f} s   {n_rtk} solutions, 3-D rms vs truth {e_rtk:.3f} m")
        print(f"deepnav read+SPP+write_pos     {t_dn:7.3f} s   {n_dn} solutions, 3-D rms vs truth {e_dn:.3f} m")
        print(f"deepnav run_spp (no plots)     {t_cli:7.3f} s")
        print(f"ratio RTKLIB/deepnav: {res['ratio']:.2f} (SPP + .pos), {res['ratio_cli']:.2f} "
              f"(CLI work); target >= 1")
        return res


if __name__ == "__main__":
    main(sys.argv[1:])
