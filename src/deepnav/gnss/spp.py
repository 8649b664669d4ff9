"""Single-point positioning: weighted least squares, DOPs, residuals, RAIM (FDE).

Frame ECEF (WGS-84), units m, s. Per epoch, GPS L1 C/A pseudoranges ``P_j`` at
the receiver time tag ``t_R`` (GPST, the receiver's clock).

Transmit time and satellite state (independent of the receiver clock because
``P`` contains it): ``t_s = t_R - P/c - dt_s(t_s)`` (two evaluations); satellite
ECEF position ``r_s`` at ``t_s``.

Pseudorange model (:func:`pseudorange_model`), state ``x = [r (3), c dt_r]``::

    P_hat = |r_s - r| + (OMEGA_E / c)(x_s y - y_s x) + c dt_r - c (dt_s - TGD) + I + T
    H_j   = [-u_j + (OMEGA_E / c)(-y_s, x_s, 0),  1],     u_j = (r_s - r) / |r_s - r|

(first-order Sagnac term; Klobuchar ``I`` from the navigation header; ``T``
Saastamoinen with Niell mapping, see :mod:`deepnav.gnss.atmosphere`).

Pseudorange-rate model (:func:`range_rate_model`), state ``y = [v (3), c ddt_r]``,
from Doppler ``rhodot = -lambda_L1 D1``::

    rhodot_hat = u . (v_s - v) + (OMEGA_E/c)(v_sx y + x_s v_y - v_sy x - y_s v_x)
                 + c ddt_r - c ddt_s
    H_j = [-u_j + (OMEGA_E/c)(-y_s, x_s, 0), 1]

(the light-time rate factor ``1/(1 + u.v_s/c)``, < 3 mm/s, is neglected here).

Weights ``W = diag(1/sigma_j^2)``::

    sigma_j^2 = a^2 + b^2 / sin^2(el) + sigma_eph^2 + (k_I I_j)^2 + (k_T T_j)^2

Gauss-Newton to ``|dx| < 1e-4 m``. DOPs from ``Q = (H^T H)^-1`` with the position
block rotated to local ENU: ``GDOP = sqrt(tr Q)``, ``PDOP``, ``HDOP`` (E, N),
``VDOP`` (U), ``TDOP``.

RAIM: global test ``SSE = v^T W v`` against ``chi2_{1-p_fa}(n - 4)``; on failure
(and ``n - 1 >= 5``) the satellite with the largest normalized residual
``|v_j| / sqrt((W^-1 - H (H^T W H)^-1 H^T)_jj)`` is excluded, the solution redone
and re-tested, up to ``max_exclusions`` times.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2

from ..constants import C_LIGHT, DEG, F_L1, OMEGA_E, SECONDS_PER_WEEK
from ..earth import dcm_en_enu, ecef_to_geodetic
from ..time import GpsTime
from . import atmosphere as atm

__all__ = ["SppConfig", "SppSolution", "pseudorange_model", "range_rate_model", "dops",
           "solve_spp", "solve_spp_obs", "epochs_from_table", "satellite_states_at_transmit",
           "RAIM_OK", "RAIM_EXCLUDED", "RAIM_FAIL", "RAIM_UNTESTED", "NO_SOLUTION"]

LAMBDA_L1 = C_LIGHT / F_L1

RAIM_OK = 0          # global test passed
RAIM_EXCLUDED = 1    # passed after excluding one or more satellites
RAIM_FAIL = 2        # test failed and exclusion impossible or exhausted
RAIM_UNTESTED = 3    # n - 4 == 0: no redundancy
NO_SOLUTION = 4      # fewer than 4 usable satellites or no convergence


@dataclass(frozen=True)
class SppConfig:
    """SPP settings (angles rad, lengths m). See the module doc for the models."""

    el_mask: float = 10.0 * DEG
    sigma_a_m: float = 0.3
    sigma_b_m: float = 0.3
    sigma_eph_m: float = 0.3
    iono_k: float = 0.1
    tropo_k: float = 0.05
    prr_sigma_m_s: float = 0.1
    iono: bool = True
    tropo: bool = True
    tropo_mapping: str = "niell"
    sagnac: bool = True
    use_tgd: bool = True
    raim: bool = True
    p_fa: float = 1e-3
    max_exclusions: int = 2
    max_iter: int = 12
    systems: str = "G"


@dataclass(frozen=True)
class SppSolution:
    """Per-epoch solutions (E epochs, S satellites).

    week (E,), sow (E,) receiver time tags; r_e (E,3) m; clk_m (E,) receiver clock
    bias c dt_r (m); v_e (E,3) m/s and clk_drift_m_s (E,) (NaN without Doppler);
    n_used (E,); gdop, pdop, hdop, vdop, tdop (E,); sse (E,) weighted sum of squared
    residuals, threshold (E,); raim (E,) status code; residual_m (E,S) post-fit
    pseudorange residuals of used satellites (NaN otherwise); residual_rate_m_s (E,S);
    el, az (E,S) rad; used (E,S) bool; excluded (E,S) bool (by RAIM); sats (S,);
    cov_x (E,4,4) covariance of [r_e, c dt_r] (m^2) and cov_v (E,4,4) of
    [v_e, c ddt_r] ((m/s)^2) implied by the weights, ``(H^T W H)^-1``."""

    week: np.ndarray
    sow: np.ndarray
    r_e: np.ndarray
    clk_m: np.ndarray
    v_e: np.ndarray
    clk_drift_m_s: np.ndarray
    n_used: np.ndarray
    gdop: np.ndarray
    pdop: np.ndarray
    hdop: np.ndarray
    vdop: np.ndarray
    tdop: np.ndarray
    sse: np.ndarray
    threshold: np.ndarray
    raim: np.ndarray
    residual_m: np.ndarray
    residual_rate_m_s: np.ndarray
    el: np.ndarray
    az: np.ndarray
    used: np.ndarray
    excluded: np.ndarray
    sats: tuple
    cov_x: np.ndarray | None = None
    cov_v: np.ndarray | None = None
    meta: dict = field(default_factory=dict)

    @property
    def valid(self) -> np.ndarray:
        return self.raim != NO_SOLUTION


# ----------------------------------------------------------------------- models
def pseudorange_model(x, r_sat, corr_m, sagnac: bool = True):
    """Predicted pseudoranges and Jacobian.

    x (4,) = [r_e (3) m, c dt_r m]; r_sat (n,3) satellite ECEF at transmit time;
    corr_m (n,) additive terms ``-c(dt_s - TGD) + I + T`` (m).
    Returns (P_hat (n,), H (n,4), u (n,3) unit LOS satellite minus receiver)."""
    r = np.asarray(x[:3], dtype=float)
    d = np.asarray(r_sat, dtype=float) - r
    rho = np.linalg.norm(d, axis=-1)
    u = d / rho[:, None]
    H = np.empty((len(rho), 4))
    H[:, :3] = -u
    H[:, 3] = 1.0
    if sagnac:
        rho = rho + OMEGA_E / C_LIGHT * (r_sat[:, 0] * r[1] - r_sat[:, 1] * r[0])
        H[:, 0] += -OMEGA_E / C_LIGHT * r_sat[:, 1]
        H[:, 1] += OMEGA_E / C_LIGHT * r_sat[:, 0]
    return rho + x[3] + np.asarray(corr_m, dtype=float), H, u


def range_rate_model(y, r_rx, r_sat, v_sat, sat_drift_m_s, sagnac: bool = True):
    """Predicted pseudorange rates and Jacobian w.r.t. ``y = [v_e (3) m/s, c ddt_r m/s]``.

    r_rx (3,) receiver ECEF; r_sat, v_sat (n,3) satellite ECEF position and
    Earth-relative velocity at transmit time; sat_drift_m_s (n,) ``c ddt_s``.
    Returns (rhodot_hat (n,), H (n,4))."""
    y = np.asarray(y, dtype=float)
    v = y[:3]
    r_rx = np.asarray(r_rx, dtype=float)
    d = r_sat - r_rx
    u = d / np.linalg.norm(d, axis=-1)[:, None]
    rr = np.sum(u * (v_sat - v), axis=-1)
    H = np.empty((len(rr), 4))
    H[:, :3] = -u
    H[:, 3] = 1.0
    if sagnac:
        k = OMEGA_E / C_LIGHT
        rr = rr + k * (v_sat[:, 0] * r_rx[1] + r_sat[:, 0] * v[1] - v_sat[:, 1] * r_rx[0]
                       - r_sat[:, 1] * v[0])
        H[:, 0] += -k * r_sat[:, 1]
        H[:, 1] += k * r_sat[:, 0]
    return rr + y[3] - np.asarray(sat_drift_m_s, dtype=float), H


def dops(H, r_e):
    """(GDOP, PDOP, HDOP, VDOP, TDOP) from an unweighted geometry matrix H (n,4) at
    receiver r_e (position block rotated into local ENU)."""
    lat, lon, _ = ecef_to_geodetic(np.asarray(r_e, dtype=float))
    C = dcm_en_enu(lat, lon)        # ENU -> ECEF
    T = np.eye(4)
    T[:3, :3] = C
    Hl = H @ T                      # columns in ENU
    try:
        Q = np.linalg.inv(Hl.T @ Hl)
    except np.linalg.LinAlgError:
        return (np.nan,) * 5
    d = np.diag(Q)
    return (np.sqrt(d.sum()), np.sqrt(d[:3].sum()), np.sqrt(d[0] + d[1]), np.sqrt(d[2]),
            np.sqrt(d[3]))


# ----------------------------------------------------------------------- satellite states
def satellite_states_at_transmit(nav, sats, week0: int, sow_rcv, pr):
    """Satellite ECEF states at transmit time for all epochs and satellites.

    sow_rcv (E,) receiver tags in seconds of ``week0`` (may exceed a week); pr (E,S).
    Returns dict of arrays: pos (E,S,3), vel (E,S,3), clk (E,S), drift (E,S),
    tgd (E,S), valid (E,S)."""
    E, S = pr.shape
    pos = np.full((E, S, 3), np.nan)
    vel = np.full((E, S, 3), np.nan)
    clk = np.full((E, S), np.nan)
    drift = np.full((E, S), np.nan)
    tgd = np.full((E, S), np.nan)
    valid = np.zeros((E, S), bool)
    for j, sat in enumerate(sats):
        m = np.isfinite(pr[:, j])
        if not m.any():
            continue
        t1 = sow_rcv[m] - pr[m, j] / C_LIGHT
        st = nav.sat_state(sat, week0, t1)
        c1 = np.where(np.isfinite(st.clk_s), st.clk_s, 0.0)
        st = nav.sat_state(sat, week0, t1 - c1)
        pos[m, j], vel[m, j], clk[m, j] = st.pos_e, st.vel_e, st.clk_s
        drift[m, j], tgd[m, j] = st.clk_drift, st.tgd_s
        valid[m, j] = np.asarray(st.valid, bool) & np.all(np.isfinite(st.pos_e), axis=-1)
    return dict(pos=pos, vel=vel, clk=clk, drift=drift, tgd=tgd, valid=valid)


def _corrections(cfg, klob, r, rs, clk, tgd, tow, doy):
    """Elevation, azimuth, iono, tropo and the additive correction for one epoch."""
    lat, lon, h = ecef_to_geodetic(r)
    C = dcm_en_enu(lat, lon)
    d = rs - r
    enu = d @ C
    el = np.arctan2(enu[:, 2], np.hypot(enu[:, 0], enu[:, 1]))
    az = np.mod(np.arctan2(enu[:, 0], enu[:, 1]), 2 * np.pi)
    ok_pos = np.linalg.norm(r) > 6.0e6 and abs(h) < 1e6
    iono = np.zeros(len(el))
    tropo = np.zeros(len(el))
    if ok_pos:
        if cfg.iono and klob is not None:
            iono = atm.klobuchar_delay_m(klob[0], klob[1], lat, lon, az, el, tow)
        if cfg.tropo:
            tropo = atm.tropo_delay_m(lat, h, el, doy, cfg.tropo_mapping)
    sat_clk = clk - (tgd if cfg.use_tgd else 0.0)
    corr = -C_LIGHT * sat_clk + iono + tropo
    return el, az, iono, tropo, corr, ok_pos


def _wls(H, v, w):
    """Weighted LS step and covariance: dx = (H^T W H)^-1 H^T W v."""
    HW = H.T * w
    N = HW @ H
    Ninv = np.linalg.inv(N)
    return Ninv @ (HW @ v), Ninv


def _solve_position(cfg, klob, pr, rs, clk, tgd, tow, doy, x0, use):
    """Gauss-Newton on the satellites selected by ``use`` (bool mask). Returns
    (x, residuals over all sats, sigma over all sats, el, az, Ninv, H over all,
    converged, use mask after the elevation mask)."""
    x = x0.copy()
    use = use.copy()
    conv = False
    for it in range(cfg.max_iter):
        el, az, iono, tropo, corr, ok_pos = _corrections(cfg, klob, x[:3], rs, clk, tgd, tow, doy)
        u_now = use & ((el >= cfg.el_mask) | (not ok_pos))
        if u_now.sum() < 4:
            return x, None, None, el, az, None, None, False, u_now
        pred, H, _ = pseudorange_model(x, rs, corr, cfg.sagnac)
        sel = np.sin(np.clip(el, 1.0 * DEG, None))
        var = cfg.sigma_a_m ** 2 + (cfg.sigma_b_m / sel) ** 2 + cfg.sigma_eph_m ** 2 \
            + (cfg.iono_k * iono) ** 2 + (cfg.tropo_k * tropo) ** 2
        if not ok_pos:
            var = np.full(len(el), 100.0 ** 2)
        v = pr - pred
        try:
            dx, Ninv = _wls(H[u_now], v[u_now], 1.0 / var[u_now])
        except np.linalg.LinAlgError:
            return x, None, None, el, az, None, None, False, u_now
        x = x + dx
        if np.linalg.norm(dx) < 1e-4 and ok_pos:
            conv = True
            break
    el, az, iono, tropo, corr, ok_pos = _corrections(cfg, klob, x[:3], rs, clk, tgd, tow, doy)
    u_now = use & (el >= cfg.el_mask)
    pred, H, _ = pseudorange_model(x, rs, corr, cfg.sagnac)
    sel = np.sin(np.clip(el, 1.0 * DEG, None))
    var = cfg.sigma_a_m ** 2 + (cfg.sigma_b_m / sel) ** 2 + cfg.sigma_eph_m ** 2 \
        + (cfg.iono_k * iono) ** 2 + (cfg.tropo_k * tropo) ** 2
    if u_now.sum() < 4:
        return x, None, None, el, az, None, None, False, u_now
    Ninv = np.linalg.inv((H[u_now].T / var[u_now]) @ H[u_now])
    return x, pr - pred, np.sqrt(var), el, az, Ninv, H, conv, u_now


def _epoch(cfg, klob, pr, rs, clk, tgd, tow, doy, x0, avail):
    """One epoch with RAIM/FDE. Returns a dict."""
    use = avail.copy()
    excluded = np.zeros_like(avail)
    res = None
    for n_excl in range(cfg.max_exclusions + 1):
        x, v, sig, el, az, Ninv, H, conv, use_m = _solve_position(cfg, klob, pr, rs, clk, tgd,
                                                                    tow, doy, x0, use)
        if v is None or not conv:
            return dict(x=x, status=NO_SOLUTION, use=use_m, excluded=excluded, el=el, az=az,
                        v=None, sse=np.nan, thr=np.nan, H=None)
        n = int(use_m.sum())
        w = 1.0 / sig[use_m] ** 2
        sse = float(np.sum(w * v[use_m] ** 2))
        dof = n - 4
        thr = float(chi2.ppf(1.0 - cfg.p_fa, dof)) if dof > 0 else np.nan
        res = dict(x=x, use=use_m, excluded=excluded.copy(), el=el, az=az, v=v, sse=sse,
                   thr=thr, H=H, Ninv=Ninv)
        if not cfg.raim:
            res["status"] = RAIM_UNTESTED if dof == 0 else RAIM_OK
            return res
        if dof == 0:
            res["status"] = RAIM_UNTESTED
            return res
        if sse <= thr:
            res["status"] = RAIM_OK if n_excl == 0 else RAIM_EXCLUDED
            return res
        if n - 1 < 5 or n_excl == cfg.max_exclusions:
            res["status"] = RAIM_FAIL
            return res
        # normalized residuals: Cov(v) = W^-1 - H N^-1 H^T
        Hu = H[use_m]
        cov_v = np.diag(sig[use_m] ** 2) - Hu @ Ninv @ Hu.T
        nr = np.abs(v[use_m]) / np.sqrt(np.clip(np.diag(cov_v), 1e-12, None))
        j = np.flatnonzero(use_m)[int(np.argmax(nr))]
        use[j] = False
        excluded[j] = True
        x0 = x
    return res


def solve_spp(week0: int, sow_rcv, sats, pr, nav, cfg: SppConfig = SppConfig(), prr=None,
              x0=None, doy=None) -> SppSolution:
    """SPP for E epochs from L1 pseudoranges pr (E,S) m (NaN = absent), optional
    pseudorange rates prr (E,S) m/s (``-lambda D1``). ``sow_rcv`` (E,) receiver time
    tags in seconds of GPST week ``week0``; ``sats`` (S,) ids; nav a broadcast source
    (``sat_state``, ``klobuchar``). ``x0`` optional initial [r_e, c dt_r]; each epoch
    starts from the previous solution. ``doy`` day of year for the Niell mapping
    (default: from week0/sow of the first epoch)."""
    sow_rcv = np.asarray(sow_rcv, dtype=float)
    pr = np.asarray(pr, dtype=float)
    E, S = pr.shape
    sats = tuple(sats)
    sysmask = np.array([s[0] in cfg.systems for s in sats], bool)
    pr = np.where(sysmask[None, :], pr, np.nan)
    st = satellite_states_at_transmit(nav, sats, week0, sow_rcv, pr)
    klob = getattr(nav, "klobuchar", None)
    if doy is None:
        import datetime as _dt
        t = GpsTime(week0, float(sow_rcv[0]) if E else 0.0).to_datetime()
        doy = (t - _dt.datetime(t.year, 1, 1)).total_seconds() / 86400.0 + 1.0
    out = {k: np.full(E, np.nan) for k in ("clk", "drift", "gdop", "pdop", "hdop", "vdop",
                                           "tdop", "sse", "thr")}
    r_e = np.full((E, 3), np.nan)
    v_e = np.full((E, 3), np.nan)
    n_used = np.zeros(E, np.int64)
    status = np.full(E, NO_SOLUTION, np.int64)
    resid = np.full((E, S), np.nan)
    resid_r = np.full((E, S), np.nan)
    el_all = np.full((E, S), np.nan)
    az_all = np.full((E, S), np.nan)
    used = np.zeros((E, S), bool)
    excl = np.zeros((E, S), bool)
    cov_x = np.full((E, 4, 4), np.nan)
    cov_v = np.full((E, 4, 4), np.nan)
    xprev = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float)
    for e in range(E):
        avail = st["valid"][e] & np.isfinite(pr[e])
        if avail.sum() < 4:
            continue
        tow = np.mod(sow_rcv[e], SECONDS_PER_WEEK)
        rs = np.where(avail[:, None], st["pos"][e], 0.0)
        clk = np.where(avail, st["clk"][e], 0.0)
        tgd = np.where(avail, st["tgd"][e], 0.0)
        p = np.where(avail, pr[e], 0.0)
        d = doy + (sow_rcv[e] - sow_rcv[0]) / 86400.0
        with np.errstate(invalid="ignore", divide="ignore"):
            res = _epoch(cfg, klob, p, rs, clk, tgd, tow, d, xprev, avail)
        el_all[e], az_all[e] = np.where(avail, res["el"], np.nan), np.where(avail, res["az"], np.nan)
        excl[e] = res["excluded"]
        status[e] = res["status"]
        if res["status"] == NO_SOLUTION:
            continue
        x = res["x"]
        xprev = x
        u = res["use"]
        r_e[e], out["clk"][e] = x[:3], x[3]
        n_used[e] = u.sum()
        used[e] = u
        resid[e, u] = res["v"][u]
        out["sse"][e], out["thr"][e] = res["sse"], res["thr"]
        cov_x[e] = res["Ninv"]
        g = dops(res["H"][u], x[:3])
        for k, val in zip(("gdop", "pdop", "hdop", "vdop", "tdop"), g):
            out[k][e] = val
        if prr is not None:
            m = u & np.isfinite(prr[e]) & np.all(np.isfinite(st["vel"][e]), axis=-1)
            if m.sum() >= 4:
                y0 = np.zeros(4)
                pred, Hr = range_rate_model(y0, x[:3], rs[m], st["vel"][e][m],
                                            C_LIGHT * st["drift"][e][m], cfg.sagnac)
                # the model is linear in y: one step solves it
                dy, cov_v[e] = _wls(Hr, prr[e][m] - pred,
                                    np.full(m.sum(), 1.0 / cfg.prr_sigma_m_s ** 2))
                pred2, _ = range_rate_model(dy, x[:3], rs[m], st["vel"][e][m],
                                            C_LIGHT * st["drift"][e][m], cfg.sagnac)
                v_e[e], out["drift"][e] = dy[:3], dy[3]
                resid_r[e, m] = prr[e][m] - pred2
    return SppSolution(np.full(E, week0, np.int64), sow_rcv, r_e, out["clk"], v_e, out["drift"],
                       n_used, out["gdop"], out["pdop"], out["hdop"], out["vdop"], out["tdop"],
                       out["sse"], out["thr"], status, resid, resid_r, el_all, az_all, used,
                       excl, sats, cov_x, cov_v, {"config": repr(cfg)})


def solve_spp_obs(obs, nav, cfg: SppConfig = SppConfig()) -> SppSolution:
    """SPP on a :class:`~deepnav.gnss.rinex_obs.ObsData` (L1 code, Doppler if present)."""
    week0 = int(obs.week[0]) if obs.n_epochs else 0
    sow = (obs.week - week0) * float(SECONDS_PER_WEEK) + obs.sow
    pr = obs.pseudorange_l1()
    dop = obs.doppler_l1()
    prr = None if not np.isfinite(dop).any() else -LAMBDA_L1 * dop
    return solve_spp(week0, sow, obs.sats, pr, nav, cfg, prr)


def epochs_from_table(table):
    """(week0, sow_rcv (E,), sats (S,), pr (E,S), prr (E,S), k (E,)) from a simulated
    :class:`~deepnav.gnss.observables.ObservationTable`, using the receiver time tag
    ``t_rx_clock_s`` as a real receiver would."""
    k = np.asarray(table["k"])
    ks, inv = np.unique(k, return_inverse=True)
    sats = tuple(sorted(set(np.asarray(table["sat"]).tolist())))
    col = {s: i for i, s in enumerate(sats)}
    j = np.array([col[s] for s in np.asarray(table["sat"]).tolist()], dtype=np.int64)
    E, S = len(ks), len(sats)
    pr = np.full((E, S), np.nan)
    prr = np.full((E, S), np.nan)
    pr[inv, j] = table["pr_m"]
    prr[inv, j] = table["prr_m_s"]
    tclk = np.zeros(E)
    tclk[inv] = table["t_rx_clock_s"]
    t0 = table.t0
    return t0.week, t0.sow + tclk, sats, pr, prr, ks
