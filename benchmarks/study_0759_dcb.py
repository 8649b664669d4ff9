"""Study: why the ionosphere-free SPP of station 0759 (Trimble 5700, C1 + P2) sits
+2.6 m high, and how much a P1-C1 code-bias correction can remove.

Run: .venv/bin/python benchmarks/study_0759_dcb.py      (~20 s; prints a report)

Data: ``../shared/data/station-0759-2005-04-02`` (120 epochs, 30 s, 2 April 2005
00:00-01:00 GPST), receiver held at the RINEX header position ``R0``.

1. **Residuals at R0** per epoch e and satellite j (elevation mask 10 deg)::

       v_IF = (a1 C1 - a2 P2) - (rho + Sagnac - c dt_s + T)          (no TGD: IF clock)
       v_L1 = C1 - (rho + Sagnac - c (dt_s - TGD) + T + I_klob)

   ``a1 = 2.546``, ``a2 = 1.546``; ``T`` Saastamoinen + Niell (deepnav's model);
   ``I_klob`` broadcast Klobuchar. Decomposed by a two-way fixed-effects fit
   ``v_ej = c_e + b_j + w_ej`` (c_e common clock per epoch, b_j per-satellite
   offset, mean zero over the satellites), plus the within-satellite remainder's
   std, trend and regression on the Niell wet mapping (a zenith troposphere error
   ``dZ`` would show as ``w = dZ m(el)``).
2. **Projection**: per epoch the SPP's weighted least squares ``dx = (H'WH)^-1 H'W v``
   with deepnav's weights, averaged over the hour, for v = the full residual, for
   b_j alone and for w alone. (Over one hour a slowly varying per-satellite error
   of any origin looks like b_j: the projection says how much is per-satellite-constant,
   not why.)
3. **Elevation masks** 10/15/20/25 deg: IF and L1 SPP (deepnav) mean ENU.
4. **Multipath / noise**: code-minus-carrier ``MP1``, ``MP2`` (arc means removed) per
   satellite; their correlation time; a Monte Carlo of the hour-mean up error that
   noise of that size and correlation produces in the IF solution (is +2.6 m a plausible
   noise outcome?).
5. **Geometry-free** ``P2 - C1 - c (gamma-1) TGD`` against ``(gamma-1) I_klob``: the
   per-satellite offset ``g_j = (gamma-1)(I - I_klob) + DCB_P1C1,j + receiver``. Note the
   identity ``b_j(IF) - b_j(L1) = -a2 g_j`` (the IF and L1 residuals differ by exactly
   that): the geometry-free data cannot split Klobuchar error from DCB without an
   external ionosphere; reported for completeness.
6. **Independent P1-C1 values** (none is in the shared data; nothing is fitted here):
   (a) CODE's December-2004 monthly average, the set IGS announced for data from
   16 Jan 2005 on, i.e. in force on 2 April 2005, and (b) the 30-day set ending
   19 Nov 2005 -- both as distributed in J. Ray's ``cc2noncc.f`` (historic DATA sets);
   (c) CODE July 2010 (RTKLIB ``data/P1C1_ALL.DCB``) for the PRNs still flown by the same
   satellite (SVN) as in 2005 (PRN->SVN from the navsu ``constSvnData`` table, Stanford
   GPS Lab: G01 SVN32 -> SVN49 and G07 SVN37 -> SVN48 changed, G24 unknown in 2010).
   2010 vs November 2020 (RTKLIB ``data/dcb/P1C12011.DCB``) for five unchanged IIR
   satellites shows the decade-scale stability. For each table: predicted IF offsets
   ``-a1 c DCB_j`` against the measured b_j, then the table written as a CODE file, read
   back by ``deepnav.gnss.dcb`` and applied: IF and L1 SPP; RTKLIB IFLC (pyrtklib)
   without DCB as the reference figure.
7. **Noise floor**: the 3-D scatter of the epoch solutions about their mean, and the
   same (with and without the Dec-2004 table) after carrier smoothing of the IF code
   (``SppConfig.smooth_epochs``, the Hatch filter of :mod:`deepnav.gnss.smoothing`).
"""
from __future__ import annotations

import math
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("DEEPNAV_SHARED_DATA", ROOT.parent / "shared" / "data"))
STA = DATA / "station-0759-2005-04-02"
R0 = np.array([-3976219.5082, 3382372.5671, 3652512.9849])

#: CODE monthly P1-C1 satellite biases (ns) as shipped with RTKLIB 2.4.x
#: (github.com/tomojitakasu/RTKLIB, data/P1C1_ALL.DCB, computed 27-JUL-10, and
#: data/dcb/P1C12011.DCB = "CODE'S MONTHLY GPS P1-C1 DCB SOLUTION, YEAR 2020, MONTH 11"),
#: only the PRNs of this file.
P1C1_2010_07 = {"G01": 1.419, "G03": -0.409, "G04": 0.655, "G07": 1.064, "G08": -0.965,
                "G11": -0.152, "G19": -2.216, "G20": -1.706, "G23": -0.022, "G24": -0.515,
                "G28": -0.812}
P1C1_2020_11 = {"G01": 1.496, "G03": 0.993, "G04": 0.544, "G07": 0.548, "G08": -0.450,
                "G11": -0.364, "G19": -2.305, "G20": -2.146, "G23": 0.745, "G24": 1.145,
                "G28": -0.859}
#: CODE (AIUB, S. Schaer) monthly-average P1-C1 biases (ns) as distributed with J. Ray's
#: cc2noncc.f (github.com/ianmartin/cc2noncc, historic DATA sets in the comments): the
#: December 2004 set, announced for data from 16 Jan 2005 on (IGS Mail #5078) -- the set
#: in force on 2 April 2005 -- and the 30-day set ending 19 Nov 2005 (IGS Mail #5260).
#: Every PRN here was flown by the same satellite (SVN) from Dec 2004 to Nov 2005.
P1C1_2004_12 = {"G01": -0.028, "G03": 0.077, "G04": 1.334, "G07": -0.912, "G08": -0.335,
                "G11": 0.535, "G19": -2.269, "G20": -1.105, "G23": -0.221, "G24": 0.152,
                "G28": -0.205}
P1C1_2005_11 = {"G01": -0.233, "G03": -0.163, "G04": 1.234, "G07": -1.132, "G08": -0.416,
                "G11": 0.591, "G19": -2.026, "G20": -1.228, "G23": 0.130, "G24": -0.069,
                "G28": -0.232}
#: PRN -> SVN (navsu constSvnData): 2005-04, 2010-07, 2020-11 (None: not flown / unknown)
SVN = {"G01": (32, 49, 63), "G03": (33, 33, 69), "G04": (34, 34, 74), "G07": (37, 48, 48),
       "G08": (38, 38, 72), "G11": (46, 46, 46), "G19": (59, 59, 59), "G20": (51, 51, 51),
       "G23": (60, 60, 60), "G24": (24, None, 65), "G28": (44, 44, 44)}


def same_svn(table_col: int) -> list[str]:
    return [p for p, s in SVN.items() if s[table_col] == s[0]]


def write_dcb(path: Path, values_ns: dict, title: str) -> None:
    rows = "".join(f"{s:<26}{v:9.3f}{0.005:12.3f}\n" for s, v in sorted(values_ns.items()))
    path.write_text(f"{title}\n{'-' * 80}\n\nDIFFERENTIAL (P1-C1) CODE BIASES FOR SATELLITES"
                    f" AND RECEIVERS:\n\nPRN / STATION NAME        VALUE (NS)  RMS (NS)\n"
                    f"***   ****************    *****.***   *****.***\n{rows}\n")


def load():
    from deepnav.gnss.rinex_nav import read_rinex_nav
    from deepnav.gnss.rinex_obs import read_rinex_obs
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_rinex_obs(STA / "07590920.05o"), read_rinex_nav(STA / "07590920.05n")


def residuals(obs, nav):
    """Residuals at R0 and their ingredients (dict of (E,S) arrays)."""
    from deepnav.constants import C_LIGHT, F_L1, F_L2, OMEGA_E, SECONDS_PER_WEEK
    from deepnav.earth import ecef_to_geodetic
    from deepnav.gnss import atmosphere as atm
    from deepnav.gnss.spp import satellite_states_at_transmit
    from deepnav.gnss.visibility import elevation_azimuth
    E, S = obs.n_epochs, len(obs.sats)
    C1, P2 = obs.obs["C1"], obs.obs["P2"]
    week0 = int(obs.week[0])
    sow = (obs.week - week0) * float(SECONDS_PER_WEEK) + obs.sow
    st = satellite_states_at_transmit(nav, obs.sats, week0, sow, C1)
    rs = st["pos"]
    lat, lon, h = ecef_to_geodetic(R0)
    rho = np.linalg.norm(rs - R0, axis=-1) + OMEGA_E / C_LIGHT * (rs[..., 0] * R0[1]
                                                                  - rs[..., 1] * R0[0])
    el, az = elevation_azimuth(np.broadcast_to(R0, (E * S, 3)), rs.reshape(-1, 3))
    el, az = el.reshape(E, S), az.reshape(E, S)
    T = atm.tropo_delay_m(lat, h, el, 92.0, "niell")
    mw = atm.niell_mapping(el, lat, h, 92.0)[1]
    tow = np.mod(sow, SECONDS_PER_WEEK)
    I = atm.klobuchar_delay_m(nav.klobuchar[0], nav.klobuchar[1], lat, lon, az, el, tow[:, None])
    g = (F_L1 / F_L2) ** 2
    a1, a2 = g / (g - 1.0), 1.0 / (g - 1.0)
    clk, tgd = st["clk"], st["tgd"]
    v_if = a1 * C1 - a2 * P2 - (rho - C_LIGHT * clk + T)
    v_l1 = C1 - (rho - C_LIGHT * (clk - tgd) + T + I)
    gf = P2 - C1 - C_LIGHT * (g - 1.0) * tgd - (g - 1.0) * I
    lam1, lam2 = C_LIGHT / F_L1, C_LIGHT / F_L2
    L1, L2 = obs.obs["L1"] * lam1, obs.obs["L2"] * lam2
    mp1 = C1 - L1 - 2.0 / (g - 1.0) * (L1 - L2)          # C1 multipath + noise + const
    mp2 = P2 - L2 - 2.0 * g / (g - 1.0) * (L1 - L2)
    return dict(v_if=v_if, v_l1=v_l1, gf=gf, el=el, az=az, T=T, mw=mw, I=I, u=(rs - R0)
                / np.linalg.norm(rs - R0, axis=-1)[..., None], sow=sow, valid=st["valid"],
                mp1=mp1, mp2=mp2, a1=a1, a2=a2, g=g, lat=lat, lon=lon)


def fixed_effects(v, m, iters=300):
    """v_ej = c_e + b_j + w_ej on cells m (alternating means); b mean zero."""
    r = np.where(m, v, np.nan)
    S = r.shape[1]
    b = np.zeros(S)
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(iters):
            c = np.nanmean(r - b, 1)
            b = np.nan_to_num(np.nanmean(r - c[:, None], 0))
            b -= np.mean(b[m.any(0)])
        c = np.nanmean(r - b, 1)
    b = np.where(m.any(0), b, np.nan)
    return b, c, r - c[:, None] - np.nan_to_num(b)[None, :]


def project(R, v, m, nf):
    """Mean ENU of the per-epoch WLS projection of v (deepnav's SPP weights)."""
    from deepnav.earth import dcm_en_enu
    C = dcm_en_enu(R["lat"], R["lon"])
    out = []
    for e in range(v.shape[0]):
        mm = m[e] & np.isfinite(v[e])
        if mm.sum() < 5:
            continue
        H = np.c_[-R["u"][e, mm] @ C, np.ones(mm.sum())]
        s = np.sin(R["el"][e, mm])
        w = 1.0 / (nf * (0.09 + 0.09 / s ** 2) + 0.09 + (0.05 * R["T"][e, mm]) ** 2)
        out.append(np.linalg.solve(H.T @ (H * w[:, None]), H.T @ (w * v[e, mm]))[:3])
    return np.mean(out, 0)


def spp_enu(obs, nav, iono_free, el_mask_deg=10.0, smooth=0):
    from deepnav.constants import DEG
    from deepnav.earth import dcm_en_enu, ecef_to_geodetic
    from deepnav.gnss.spp import SppConfig, solve_spp_obs
    s = solve_spp_obs(obs, nav, SppConfig(iono_free=iono_free, el_mask=el_mask_deg * DEG,
                                          smooth_epochs=smooth))
    lat, lon, _ = ecef_to_geodetic(R0)
    e = (s.r_e - R0) @ dcm_en_enu(lat, lon)
    e = e[np.all(np.isfinite(e), 1)]
    return float(np.sqrt(np.mean(np.sum(e * e, 1)))), e.mean(0)


def scatter_3d(rms, mean):
    """3-D rms about the mean: sqrt(rms^2 - |mean|^2)."""
    return float(np.sqrt(max(rms * rms - float(np.sum(np.square(mean))), 0.0)))


def arc_stats(x, m, dt):
    """Per satellite: std of x minus its mean, and the integrated correlation time
    ``dt (1 + 2 sum_k rho_k)`` (s, sum up to the first zero of the autocorrelation)."""
    sd, tau = [], []
    for j in range(x.shape[1]):
        y = x[m[:, j], j]
        if y.size < 20:
            sd.append(np.nan)
            tau.append(np.nan)
            continue
        y = y - y.mean()
        sd.append(float(y.std()))
        ac = np.correlate(y, y, "full")[y.size - 1:] / (y.var() * y.size)
        k0 = int(np.argmax(ac <= 0.0)) if (ac <= 0.0).any() else y.size
        tau.append(float(dt * (1.0 + 2.0 * ac[1:k0].sum())))   # integrated corr. time
    return np.array(sd), np.array(tau)


def noise_bias_mc(R, m, sd_if, tau, nf, n=400, seed=5):
    """Monte Carlo: Gauss-Markov per-satellite noise (sd, tau) in the IF residual ->
    distribution of the hour-mean up error of the WLS solution."""
    rng = np.random.default_rng(seed)
    E, S = m.shape
    dt = 30.0
    ups = []
    for _ in range(n):
        v = np.zeros((E, S))
        for j in range(S):
            if not np.isfinite(sd_if[j]):
                continue
            t_int = max(tau[j], dt)            # integrated time = dt (1+phi)/(1-phi)
            phi = (t_int - dt) / (t_int + dt)
            w = rng.standard_normal(E) * sd_if[j] * math.sqrt(1 - phi * phi)
            x = rng.standard_normal() * sd_if[j]
            for e in range(E):
                x = phi * x + w[e]
                v[e, j] = x
        ups.append(project(R, np.where(m, v, np.nan), m, nf)[2])
    return np.array(ups)


def rtklib_iflc(obs_path: Path, nav_path: Path, out: Path):
    """RTKLIB 2.4.3 postpos, PMODE_SINGLE, IONOOPT_IFLC, Saastamoinen, 10 deg: (rms, mean ENU)."""
    import pyrtklib as p
    popt = p.prcopt_default
    popt.mode = p.PMODE_SINGLE
    popt.navsys = p.SYS_GPS
    popt.ionoopt = p.IONOOPT_IFLC
    popt.tropopt = 1
    popt.elmin = 10.0 * math.pi / 180.0
    sopt = p.solopt_default
    sopt.posf = 1                         # SOLF_XYZ
    fopt = p.filopt_t()
    ts, te = p.gtime_t(), p.gtime_t()
    ret = p.postpos(ts, te, 0.0, 0.0, popt, sopt, fopt, [str(obs_path), str(nav_path)], 2,
                    p.Arr1Dchar(str(out)), "", "")
    if ret != 0:
        raise RuntimeError(f"postpos returned {ret}")
    from deepnav.earth import dcm_en_enu, ecef_to_geodetic
    from deepnav.io.reference import read_rtklib_pos
    r = read_rtklib_pos(out)
    lat, lon, _ = ecef_to_geodetic(R0)
    e = (r.r_e - R0) @ dcm_en_enu(lat, lon)
    return float(np.sqrt(np.mean(np.sum(e * e, 1)))), e.mean(0)


def compare_table(name, vals, ok_sats, obs, nav, R, m, b_if, nf_if, td: Path) -> dict:
    """Predicted IF offsets ``-a1 c DCB_j`` of a table against the measured ``b_j``
    (satellites ``ok_sats`` with epochs, means removed), then the table written as a
    CODE file, read back with :func:`deepnav.gnss.dcb.read_code_dcb` and applied: IF and
    L1 SPP, IF offsets after."""
    from scipy.stats import t as student_t

    from deepnav.constants import C_LIGHT
    from deepnav.gnss.dcb import apply_p1c1, read_code_dcb
    sats, a1 = obs.sats, R["a1"]
    used = [s for s in ok_sats if m[:, sats.index(s)].any()]
    pred = np.array([-a1 * C_LIGHT * 1e-9 * vals[s] for s in used])
    meas = np.array([b_if[sats.index(s)] for s in used])
    pred, meas = pred - pred.mean(), meas - meas.mean()
    cc = float(np.corrcoef(pred, meas)[0, 1])
    tt = cc * math.sqrt(len(used) - 2) / math.sqrt(1.0 - cc * cc)
    p_one = float(student_t.sf(tt, len(used) - 2))
    rms_b, rms_a = float(np.sqrt(np.mean(meas ** 2))), float(np.sqrt(np.mean((meas - pred) ** 2)))
    print(f"\n    table {name}: satellites {' '.join(used)}")
    print(f"      predicted -a1 c DCB (m, mean removed) {fmt(pred)}")
    print(f"      measured b_j (m, mean removed)        {fmt(meas)}")
    print(f"      correlation {cc:+.2f} (n = {len(used)}, one-sided p = {p_one:.3f}); offsets rms "
          f"{rms_b:.2f} m -> {rms_a:.2f} m after subtracting the prediction")
    f = td / f"{name.split()[0]}.DCB"
    write_dcb(f, {s: vals[s] for s in ok_sats}, f"CODE P1-C1 {name} (see study_0759_dcb.py)")
    o2, rep = apply_p1c1(obs, read_code_dcb(f))
    ri, ei = spp_enu(o2, nav, True)
    rl, el_ = spp_enu(o2, nav, False)
    b2 = fixed_effects(residuals(o2, nav)["v_if"], m)[0]
    miss = f", none for {' '.join(rep['missing'])}" if rep["missing"] else ""
    print(f"      applied ({len(rep['applied'])} sats{miss}): IF {ri:.2f} m {fmt(ei)} scatter "
          f"{scatter_3d(ri, ei):.2f} m | L1 {rl:.2f} m {fmt(el_)}")
    print(f"      IF offsets after {fmt(b2)}; their projection "
          f"{fmt(project(R, np.where(m, b2[None, :], np.nan), m, nf_if))}")
    return dict(sats=used, corr=cc, p=p_one, rms_before=rms_b, rms_after=rms_a, if_rms=ri,
                if_enu=ei, l1_rms=rl, l1_enu=el_, b_after=b2)


def fmt(v, n=2):
    return "[" + ", ".join(f"{x:+.{n}f}" if np.isfinite(x) else "  nan" for x in v) + "]"


def main() -> dict:
    from deepnav.constants import DEG
    from deepnav.gnss.dcb import apply_p1c1, read_code_dcb
    if not STA.exists():
        print(f"skip: {STA} absent")
        return {}
    obs, nav = load()
    R = residuals(obs, nav)
    sats = obs.sats
    a1, a2 = R["a1"], R["a2"]
    nf_if = a1 * a1 + a2 * a2
    m = (R["el"] > 10 * DEG) & np.isfinite(R["v_if"]) & R["valid"]
    out = {}
    print(f"satellites {' '.join(sats)}")
    print(f"epochs used per satellite {m.sum(0).tolist()}")
    print(f"mean elevation (deg)      {fmt(np.nanmean(np.where(m, R['el'], np.nan), 0) / DEG, 1)}")
    # 1. fixed effects
    res = {}
    for k in ("v_if", "v_l1"):
        b, c, w = fixed_effects(R[k], m)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sd = np.nanstd(w, 0)
        # within-satellite regression on the wet mapping: w = k m_w (one k for all)
        mm = m & np.isfinite(w)
        x = R["mw"][mm] - np.array([np.nanmean(np.where(mm[:, j], R["mw"][:, j], np.nan))
                                    for j in range(len(sats))])[np.nonzero(mm)[1]]
        kz = float(np.sum(x * w[mm]) / np.sum(x * x))
        res[k] = (b, c, w)
        nfk = nf_if if k == "v_if" else 1.0
        ptz = project(R, np.where(m, kz * R["mw"], np.nan), m, nfk)
        print(f"\n[1] {k}: per-satellite offsets b_j (m) {fmt(b)}")
        print(f"    within-satellite std (m)          {fmt(sd)}")
        half = R["sow"] < R["sow"][0] + 1800.0
        bh = [fixed_effects(R[k], m & hm[:, None])[0] for hm in (half, ~half)]
        print(f"    b_j first half hour (m)           {fmt(bh[0])}")
        print(f"    b_j second half hour (m)          {fmt(bh[1])}")
        print(f"    zenith error fitted to within-satellite elevation changes: {kz:+.2f} m"
              f" -> projected ENU {fmt(ptz)}")
        out[k] = dict(b=b, sd=sd, kz=kz, halves=bh)
    # 2. projection
    b_if, _, w_if = res["v_if"]
    p_full = project(R, R["v_if"], m, nf_if)
    p_b = project(R, np.where(m, b_if[None, :], np.nan), m, nf_if)
    p_w = project(R, w_if, m, nf_if)
    print(f"\n[2] IF projection ENU: full {fmt(p_full)}  per-satellite means {fmt(p_b)}"
          f"  remainder {fmt(p_w)}")
    b_l1 = res["v_l1"][0]
    print(f"    L1 projection ENU: full {fmt(project(R, R['v_l1'], m, 1.0))}  per-satellite "
          f"means {fmt(project(R, np.where(m, b_l1[None, :], np.nan), m, 1.0))}")
    out["proj"] = dict(full=p_full, means=p_b, rest=p_w)
    # 3. masks
    print("\n[3] elevation mask: IF (3-D rms, mean ENU) | L1")
    out["mask"] = {}
    for mk in (10, 15, 20, 25):
        ri, ei = spp_enu(obs, nav, True, mk)
        rl, el_ = spp_enu(obs, nav, False, mk)
        print(f"    {mk:2d} deg: IF {ri:5.2f} m {fmt(ei)} | L1 {rl:5.2f} m {fmt(el_)}"
              f"  up IF/L1 {ei[2] / el_[2]:+.2f}; IF scatter {scatter_3d(ri, ei):.2f} m")
        out["mask"][mk] = (ri, ei, rl, el_)
    # 4. multipath
    sd1, tau1 = arc_stats(R["mp1"], m & np.isfinite(R["mp1"]), 30.0)
    sd2, tau2 = arc_stats(R["mp2"], m & np.isfinite(R["mp2"]), 30.0)
    sd_if = np.sqrt((a1 * sd1) ** 2 + (a2 * sd2) ** 2)
    tau = np.fmax(tau1, tau2)
    print(f"\n[4] MP1 std (m) {fmt(sd1)}\n    MP2 std (m) {fmt(sd2)}\n    corr. time (s) "
          f"{fmt(tau, 0)}")
    ups = noise_bias_mc(R, m, sd_if, tau, nf_if)
    p_exceed = float(np.mean(np.abs(ups) >= abs(p_full[2])))
    print(f"    Monte Carlo (400 runs) hour-mean up error from noise of that size: std "
          f"{ups.std():.2f} m; P(|up| >= {abs(p_full[2]):.2f} m) = {p_exceed:.3f}")
    out["mc"] = dict(std=float(ups.std()), p=p_exceed)
    # 5. geometry-free
    gb, _, gw = fixed_effects(R["gf"], m & np.isfinite(R["gf"]))
    print(f"\n[5] geometry-free offsets g_j (m) {fmt(gb)}")
    print(f"    identity check b_IF - b_L1 + a2 g: max |.| "
          f"{np.nanmax(np.abs(b_if - b_l1 + a2 * gb)):.2e} m")
    # 6. independent DCB tables
    d = np.array([P1C1_2004_12[s] - P1C1_2005_11[s] for s in sats])
    print(f"\n[6] CODE P1-C1: Dec 2004 minus Nov 2005 (ns) {fmt(d)} (rms {np.sqrt(np.mean(d*d)):.2f})")
    both = [s for s in same_svn(1) if s in same_svn(2)]
    d = np.array([P1C1_2010_07[s] - P1C1_2020_11[s] for s in both])
    print(f"    Jul 2010 minus Nov 2020 for {' '.join(both)} (same SVN): {fmt(d)} ns "
          f"(rms {np.sqrt(np.mean(d*d)):.2f})")
    r0, e0 = spp_enu(obs, nav, True)
    print(f"    IF SPP without DCB {r0:.2f} m {fmt(e0)}, scatter {scatter_3d(r0, e0):.2f} m")
    tables = {"2004-12": (P1C1_2004_12, list(sats)),
              "2005-11": (P1C1_2005_11, list(sats)),
              "2010-07 same SVN": (P1C1_2010_07, same_svn(1))}
    out["tables"] = {}
    with tempfile.TemporaryDirectory() as td:
        td = Path(td)
        for name, (vals, ok_sats) in tables.items():
            out["tables"][name] = compare_table(name, vals, ok_sats, obs, nav, R, m, b_if,
                                                nf_if, td)
        print("\n[7] carrier-smoothed IF code (SppConfig.smooth_epochs = n, Hatch filter of "
              "deepnav.gnss.smoothing; single-frequency fallback cells raw):")
        o2, _ = apply_p1c1(obs, read_code_dcb(td / "2004-12.DCB"))
        for n in (10, 20, 40):
            rh, eh = spp_enu(obs, nav, True, smooth=n)
            rhd, ehd = spp_enu(o2, nav, True, smooth=n)
            print(f"      n={n:2d}: no DCB {rh:.2f} m {fmt(eh)} scatter {scatter_3d(rh, eh):.2f}"
                  f" | Dec-2004 table {rhd:.2f} m {fmt(ehd)} scatter {scatter_3d(rhd, ehd):.2f}")
            out.setdefault("hatch", {})[n] = (rh, eh, rhd, ehd)
        try:
            import pyrtklib  # noqa: F401
        except ImportError:
            print("    (pyrtklib absent: no RTKLIB reference run)")
        else:
            n0 = rtklib_iflc(STA / "07590920.05o", STA / "07590920.05n", td / "a.pos")
            print(f"    RTKLIB IFLC (no DCB): {n0[0]:.2f} m {fmt(n0[1])}  (with a DCB file: not "
                  f"run -- pyrtklib's filopt_t string fields return copies, so filopt.dcb "
                  f"cannot be set from Python)")
            out["rtklib"] = n0
    return out


if __name__ == "__main__":
    main()
