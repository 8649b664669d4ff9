"""Single-point positioning: weighted least squares, DOPs, residuals, RAIM (FDE), for
GPS, Galileo and BeiDou (MEO, IGSO, GEO), single or dual frequency.

Frame ECEF (WGS-84), units m, s. Per epoch, code pseudoranges ``P_j`` at the receiver
time tag ``t_R`` (GPST, the receiver's clock).

Transmit time and satellite state (independent of the receiver clock because
``P`` contains it): ``t_s = t_R - P/c - dt_s(t_s)`` (two evaluations); satellite
ECEF position ``r_s`` at ``t_s`` (broadcast ephemerides in GPST: BDT = GPST - 14 s and
GST are converted by the navigation reader; BeiDou GEO by its own rotation).

State ``x = [r (3), c dt_1 .. c dt_K]``: **one receiver clock per system** (GPS,
Galileo, BeiDou), so the inter-system biases -- receiver hardware delays and the
residual GPST-GST / GPST-BDT offsets -- are estimated, not assumed; ``clk_m`` is the
clock of the first system of ``cfg.systems`` that has satellites, ``clk_sys_m`` all.

Pseudorange model (:func:`pseudorange_model`), satellite j of system k::

    P_hat = |r_s - r| + (OMEGA_E / c)(x_s y - y_s x) + c dt_k - c (dt_s - g) + I + T
    H_j   = [-u_j + (OMEGA_E / c)(-y_s, x_s, 0),  e_k],    u_j = (r_s - r) / |r_s - r|

``g`` is the signal's group delay (GPS TGD x gamma, Galileo BGD, BeiDou TGD1/TGD2;
table in :mod:`deepnav.gnss.spp_signals`); with two frequencies the
ionosphere-free code and clock ``P_IF = a1 P1 - a2 P2``, ``dt_IF = dt_s - (a1 g1 -
a2 g2)`` are used and ``I = 0``. Single frequency: ``I`` from the system's broadcast
model -- GPS Klobuchar for GPS and Galileo (NeQuick-G is not implemented), BeiDou
Klobuchar (BDSA/BDSB) for BeiDou, else the GPS one -- scaled by ``(f_ref / f)^2``.
With no model the delay is left in and its uncertainty carried:
``sigma_I = iono_sigma_zenith_m * F(el) * (F_L1 / f)^2`` (single-layer obliquity F,
default 5 m zenith) and ``meta['iono']`` says so. ``T``: Saastamoinen with Niell
mapping (:mod:`deepnav.gnss.atmosphere`). ``cfg.iono = False`` declares that the
signal has no ionospheric delay (simulations without it): no term, no inflation.

Pseudorange-rate model (:func:`range_rate_model`), state ``y = [v (3), c ddt_r]``
(one drift: one oscillator), from Doppler ``rhodot = -lambda D`` (ionosphere-free
combination of the two rates when both exist and ``doppler_if``)::

    rhodot_hat = u . (v_s - v) + (OMEGA_E/c)(v_sx y + x_s v_y - v_sy x - y_s v_x)
                 + c ddt_r - c ddt_s
    H_j = [-u_j + (OMEGA_E/c)(-y_s, x_s, 0), 1]

(the light-time rate factor ``1/(1 + u.v_s/c)``, < 3 mm/s, is neglected here).

Weights ``W = diag(1/sigma_j^2)``, per signal ``i`` of the measurement::

    s_i^2     = a^2 + b^2 / sin^2(el) + s_cn0^2 10^((C/N0_ref - C/N0_i)/10) + std_i^2
    sigma_j^2 = sum_i c_i^2 s_i^2 + sigma_eph^2 + (k_I I_j)^2 + (k_T T_j)^2
                + sigma_I^2 (no model) + sigma_g^2 (unknown group delay)

(``c = 1`` single frequency, ``c = (a1, a2)`` ionosphere-free; the C/N0 term only
where C/N0 is known in dB-Hz, ``std_i`` the receiver-reported code sigma where it
has one). Rates: ``prr_sigma^2 (a1^2 + a2^2)`` for a combined rate, plus the
receiver-reported Doppler sigma squared (``lambda sigma_D``) where it has one.

Gauss-Newton to ``|dx| < 1e-4 m``, all epochs at once (:mod:`deepnav.gnss.spp_batch`).
DOPs from ``Q = (H^T H)^-1`` with the position block rotated to local ENU:
``PDOP``, ``HDOP`` (E, N), ``VDOP`` (U), ``TDOP`` (reference clock),
``GDOP = sqrt(PDOP^2 + TDOP^2)``.

RAIM: global test ``SSE = v^T W v`` against ``chi2_{1-p_fa}(n - 3 - K_used)``; on
failure (and one more satellite than the minimum left) the satellite with the
largest normalized residual ``|v_j| / sqrt((W^-1 - H (H^T W H)^-1 H^T)_jj)`` is
excluded, the solution redone and re-tested, up to ``max_exclusions`` times.
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field

import numpy as np

from ..constants import C_LIGHT, DEG, F_L1, OMEGA_E, SECONDS_PER_WEEK
from ..earth import dcm_en_enu, ecef_to_geodetic
from ..time import GpsTime
from . import spp_signals as sig
from .spp_batch import (
    IONO_BDS_KLOB,
    IONO_GPS_KLOB,
    IONO_INFLATE,
    IONO_NONE,
    NO_SOLUTION,
    RAIM_EXCLUDED,
    RAIM_FAIL,
    RAIM_OK,
    RAIM_UNTESTED,
    Batch,
    dops_batch,
    solve_batch,
    velocity_batch,
)

__all__ = ["SppConfig", "SppSolution", "pseudorange_model", "range_rate_model", "dops",
           "solve_spp", "solve_spp_obs", "epochs_from_table", "satellite_states_at_transmit",
           "RAIM_OK", "RAIM_EXCLUDED", "RAIM_FAIL", "RAIM_UNTESTED", "NO_SOLUTION"]

LAMBDA_L1 = C_LIGHT / F_L1
_SYS_ORDER = "GECRJIS"


@dataclass(frozen=True)
class SppConfig:
    """SPP settings (angles rad, lengths m). See the module doc for the models.

    iono_free: use the ionosphere-free combination where two frequencies are
    observed (:func:`solve_spp_obs`); doppler_if: combine the Dopplers too;
    iono_sigma_zenith_m: L1 zenith sigma carried when no ionosphere model exists;
    gd_unknown_sigma_m: sigma added when a signal's group delay is not broadcast;
    sigma_cn0_m, cn0_ref_dbhz: C/N0 weighting term; use_rcv_std: add the receiver's
    reported code sigma; smooth_epochs: > 0 carrier-smooths the ionosphere-free code
    (Hatch filter of that many epochs, :mod:`deepnav.gnss.smoothing`; single-frequency
    cells stay raw: their smoothing would diverge with the ionosphere) in
    :func:`solve_spp_obs`, weights unchanged (conservative)."""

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
    iono_free: bool = False
    doppler_if: bool = True
    iono_sigma_zenith_m: float = 5.0
    gd_unknown_sigma_m: float = 1.5
    sigma_cn0_m: float = 0.3
    cn0_ref_dbhz: float = 45.0
    use_rcv_std: bool = True
    smooth_epochs: int = 0


@dataclass(frozen=True, kw_only=True)
class SppSolution:
    """Per-epoch solutions (E epochs, S satellites).

    week (E,), sow (E,) receiver time tags; r_e (E,3) m; clk_m (E,) receiver clock
    bias c dt_r (m) of the reference system; v_e (E,3) m/s and clk_drift_m_s (E,) (NaN
    without Doppler); n_used (E,); gdop, pdop, hdop, vdop, tdop (E,); sse (E,) weighted
    sum of squared residuals, threshold (E,); raim (E,) status code; residual_m (E,S)
    post-fit pseudorange residuals of used satellites (NaN otherwise);
    residual_rate_m_s (E,S); el, az (E,S) rad; used (E,S) bool; excluded (E,S) bool (by
    RAIM); sats (S,); cov_x (E,4,4) covariance of [r_e, c dt_ref] (m^2) and cov_v
    (E,4,4) of [v_e, c ddt_r] ((m/s)^2) implied by the weights, ``(H^T W H)^-1``;
    clk_sys_m {system: (E,) m} the clock of every system (NaN where it has no used
    satellite); ref_sys (E,) the system letter of ``clk_m``; meta: config, the
    ionosphere treatment per system (``meta['iono']``), signal counts."""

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
    clk_sys_m: dict = field(default_factory=dict)
    ref_sys: np.ndarray | None = None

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
    tgd (E,S), rec (E,S) ephemeris row (-1 none), valid (E,S)."""
    E, S = pr.shape
    pos = np.full((E, S, 3), np.nan)
    vel = np.full((E, S, 3), np.nan)
    clk = np.full((E, S), np.nan)
    drift = np.full((E, S), np.nan)
    tgd = np.full((E, S), np.nan)
    rec = np.full((E, S), -1, np.int64)
    valid = np.zeros((E, S), bool)
    clock = getattr(nav, "sat_clock", None)
    for j, sat in enumerate(sats):
        m = np.isfinite(pr[:, j])
        if not m.any():
            continue
        t1 = sow_rcv[m] - pr[m, j] / C_LIGHT
        # the first evaluation serves only its clock (NavigationData.sat_clock: the same
        # numbers without the orbit); other sources give a whole state
        c1 = clock(sat, week0, t1) if clock is not None else nav.sat_state(sat, week0, t1).clk_s
        c1 = np.where(np.isfinite(c1), c1, 0.0)
        st = nav.sat_state(sat, week0, t1 - c1)
        pos[m, j], vel[m, j], clk[m, j] = st.pos_e, st.vel_e, st.clk_s
        drift[m, j], tgd[m, j] = st.clk_drift, st.tgd_s
        rec[m, j] = np.asarray(getattr(st, "record", np.full(m.sum(), -1)))
        valid[m, j] = np.asarray(st.valid, bool) & np.all(np.isfinite(st.pos_e), axis=-1)
    return dict(pos=pos, vel=vel, clk=clk, drift=drift, tgd=tgd, rec=rec, valid=valid)


def _iono_models(nav, systems, cfg):
    """{system: (model id, text)} for single-frequency signals."""
    klob = getattr(nav, "klobuchar", None)
    iono = getattr(nav, "iono", {}) or {}
    bklob = (np.asarray(iono["BDSA"], float), np.asarray(iono["BDSB"], float)) \
        if "BDSA" in iono and "BDSB" in iono else None
    out = {}
    for s in systems:
        if not cfg.iono:
            out[s] = (IONO_NONE, "none (iono=False: no ionospheric delay in the signal)")
        elif s == "C" and bklob is not None:
            out[s] = (IONO_BDS_KLOB, "BeiDou Klobuchar (BDSA/BDSB)")
        elif klob is not None:
            out[s] = (IONO_GPS_KLOB, "GPS Klobuchar" + (" (no NeQuick-G: GPS model used)"
                                                        if s == "E" else
                                                        " (no BDS coefficients)" if s == "C"
                                                        else ""))
        elif bklob is not None:
            out[s] = (IONO_BDS_KLOB, "BeiDou Klobuchar (BDSA/BDSB; no GPS coefficients"
                                     + (", no NeQuick-G)" if s == "E" else ")"))
        else:
            out[s] = (IONO_INFLATE, f"NO MODEL: delay uncorrected, sigma inflated by "
                                    f"{cfg.iono_sigma_zenith_m:g} m x obliquity x (f_L1/f)^2")
    return out, klob, bklob


def solve_spp(week0: int, sow_rcv, sats, pr, nav, cfg: SppConfig = SppConfig(), prr=None,
              x0=None, doy=None, *, code: sig.CodeObs | None = None) -> SppSolution:
    """SPP for E epochs from code pseudoranges pr (E,S) m (NaN = absent), optional
    pseudorange rates prr (E,S) m/s (``-lambda D``). ``sow_rcv`` (E,) receiver time
    tags in seconds of GPST week ``week0``; ``sats`` (S,) ids; nav a broadcast source
    (``sat_state``, ``klobuchar``, ``iono``). ``x0`` optional initial [r_e, c dt_r]
    (every epoch starts from it; default the Earth's centre). ``doy`` day of year for
    the Niell mapping (default: from week0/sow of the first epoch).

    ``code`` (:class:`~deepnav.gnss.spp_signals.CodeObs`, from
    :func:`solve_spp_obs`) says which signal(s) each cell holds (group delays,
    ionosphere-free pairs, C/N0 and receiver sigmas); without it every cell is the
    system's legacy single-frequency signal (GPS L1 C/A, Galileo E1, BeiDou B1I:
    ``dt_s - tgd`` of the record, GPS Klobuchar at L1 for all systems, as the
    simulator does)."""
    sow_rcv = np.asarray(sow_rcv, dtype=float)
    pr = np.asarray(pr, dtype=float)
    E, S = pr.shape
    sats = tuple(sats)
    sysmask = np.array([s[0] in cfg.systems for s in sats], bool)
    pr = np.where(sysmask[None, :], pr, np.nan)
    st = satellite_states_at_transmit(nav, sats, week0, sow_rcv, pr)
    if doy is None:
        t = GpsTime(week0, float(sow_rcv[0]) if E else 0.0).to_datetime()
        doy = (t - _dt.datetime(t.year, 1, 1)).total_seconds() / 86400.0 + 1.0
    systems = [s for s in _SYS_ORDER if s in cfg.systems and any(x[0] == s for x in sats)]
    if not systems:
        systems = [cfg.systems[0] if cfg.systems else "G"]
    sysk = np.array([systems.index(s[0]) if s[0] in systems else 0 for s in sats], np.int64)
    imod, klob, bklob = _iono_models(nav, systems, cfg)
    avail = st["valid"] & np.isfinite(pr)
    # ------------------------------------------------------------ signals, clocks, weights
    if code is None:
        g1 = st["tgd"] if cfg.use_tgd else np.zeros((E, S))
        sclk = st["clk"] - g1
        freq = np.full((E, S), F_L1)
        imodel = np.array([imod[s[0]][0] if s[0] in imod else IONO_NONE for s in sats])
        if klob is not None:           # legacy: the GPS model at L1 for every system
            imodel = np.where(imodel == IONO_BDS_KLOB, IONO_GPS_KLOB, imodel)
        imodel = np.broadcast_to(imodel, (E, S)).copy()
        nf = np.ones((E, S))
        var_fix = np.zeros((E, S))
        rnf = np.ones((E, S))
        rvar = np.zeros((E, S))
    else:
        sig1, sig2 = np.asarray(code.sig1), np.asarray(code.sig2)
        f1, dual, a1, a2 = sig.combination(sig1, sig2)
        if cfg.use_tgd:
            g1 = sig.group_delay_s(sig1, nav, st["rec"])
            g2 = np.where(dual, sig.group_delay_s(sig2, nav, st["rec"]), 0.0)
        else:
            g1 = np.zeros((E, S))
            g2 = np.zeros((E, S))
        g = a1 * g1 - a2 * g2
        unknown = ~np.isfinite(g) & avail
        sclk = st["clk"] - np.nan_to_num(g)
        freq = f1
        imodel = np.array([imod[s[0]][0] if s[0] in imod else IONO_NONE for s in sats])
        imodel = np.where(dual, IONO_NONE, imodel[None, :])
        nf = a1 * a1 + a2 * a2
        rnf = nf if cfg.doppler_if else np.ones((E, S))
        rvar = np.zeros((E, S))

        def extra(cn0, std):
            v = np.zeros((E, S))
            if cfg.sigma_cn0_m > 0:
                c = np.asarray(cn0, float)
                v += np.where(np.isfinite(c), cfg.sigma_cn0_m ** 2
                              * 10.0 ** ((cfg.cn0_ref_dbhz - np.nan_to_num(c)) / 10.0), 0.0)
            if cfg.use_rcv_std:
                sd = np.asarray(std, float)
                v += np.where(np.isfinite(sd), sd * sd, 0.0)
            return v
        var_fix = a1 * a1 * extra(code.cn0_1, code.std1) + a2 * a2 * extra(code.cn0_2, code.std2)
        var_fix = var_fix + np.where(unknown, cfg.gd_unknown_sigma_m ** 2, 0.0)
        if cfg.use_rcv_std and code.prr_std is not None:
            q = np.asarray(code.prr_std, float)
            rvar = np.where(np.isfinite(q), q * q, 0.0)
    tow = np.mod(sow_rcv, SECONDS_PER_WEEK)
    doy_e = doy + (sow_rcv - (sow_rcv[0] if E else 0.0)) / 86400.0
    avail = avail & np.isfinite(sclk)
    # compact layout: per epoch only its available satellites (columns order[e, :Sm])
    Sm = max(int(avail.sum(1).max()) if E else 1, 1)
    order = np.argsort(~avail, axis=1, kind="stable")[:, :Sm]

    def gather(a):
        a = np.broadcast_to(a, (E, S) + np.shape(a)[2:])
        idx = order if a.ndim == 2 else order[..., None]
        return np.take_along_axis(a, idx, axis=1)
    cav = gather(avail)
    b = Batch(pr=np.where(cav, gather(pr), 0.0),
              rs=np.where(cav[..., None], gather(st["pos"]), np.array([2.6e7, 0.0, 0.0])),
              sclk=np.where(cav, gather(sclk), 0.0), freq=np.where(cav, gather(freq), F_L1),
              imodel=np.where(cav, gather(imodel), IONO_NONE), nf=gather(nf),
              var_fix=gather(var_fix), sysk=gather(np.broadcast_to(sysk, (E, S))),
              K=len(systems), tow=tow, doy=doy_e, klob=klob, bklob=bklob,
              prr=None if prr is None else gather(np.asarray(prr, float)),
              vs=gather(st["vel"]), drift=gather(st["drift"]), rnf=gather(rnf),
              rvar=gather(rvar))

    def scatter(a, fill):
        out = np.full((E, S), fill, dtype=np.asarray(a).dtype)
        np.put_along_axis(out, order, a, axis=1)
        return out
    P = 3 + b.K
    xinit = np.zeros(P)
    if x0 is not None:
        x0 = np.asarray(x0, float)
        xinit[:3] = x0[:3]
        if len(x0) > 3:
            xinit[3:] = x0[3]
    with np.errstate(invalid="ignore", divide="ignore"):
        r = solve_batch(b, cfg, E, Sm, cav, xinit)
    status, cuse = r["status"], r["use"]
    use = scatter(cuse, False)
    ok = status != NO_SOLUTION
    x = np.where(ok[:, None], r["x"], np.nan)
    present = r["present"] & ok[:, None]
    ref = np.where(present.any(1), np.argmax(present, axis=1), 0)
    e_ok = np.flatnonzero(ok)
    clk = np.full(E, np.nan)
    clk[e_ok] = x[e_ok, 3 + ref[e_ok]]
    clk_sys = {s: np.where(present[:, k], x[:, 3 + k], np.nan) for k, s in enumerate(systems)}
    cov_x = np.full((E, 4, 4), np.nan)
    dop = [np.full(E, np.nan) for _ in range(5)]
    v_e = np.full((E, 3), np.nan)
    drift = np.full(E, np.nan)
    cov_v = np.full((E, 4, 4), np.nan)
    resid_r = np.full((E, S), np.nan)
    if e_ok.size:
        cols = np.c_[np.zeros(e_ok.size, int), np.ones(e_ok.size, int), np.full(e_ok.size, 2),
                     3 + ref[e_ok]]
        Ni = r["Ninv"][e_ok]
        cov_x[e_ok] = np.take_along_axis(np.take_along_axis(Ni, cols[:, :, None], 1),
                                         cols[:, None, :], 2)
        lat, lon, _ = ecef_to_geodetic(x[e_ok, :3])
        dd = dops_batch(r["H"][e_ok], cuse[e_ok], dcm_en_enu(lat, lon), 3 + ref[e_ok])
        for k in range(5):
            dop[k][e_ok] = dd[k]
        if prr is not None:
            y, cv, rr = velocity_batch(b, cfg, x[e_ok, :3], cuse[e_ok], e_ok)
            v_e[e_ok], drift[e_ok], cov_v[e_ok] = y[:, :3], y[:, 3], cv
            rfull = np.full((E, Sm), np.nan)
            rfull[e_ok] = rr
            resid_r = scatter(rfull, np.nan)
    resid = np.where(use, scatter(r["v"], np.nan), np.nan)
    el_all = np.where(avail, scatter(r["el"], np.nan), np.nan)
    az_all = np.where(avail, scatter(r["az"], np.nan), np.nan)
    excl = scatter(r["excl"], False)
    n_used = use.sum(1).astype(np.int64)
    meta = {"config": repr(cfg), "systems": "".join(systems),
            "iono": {s: ("ionosphere-free where two frequencies, else " if cfg.iono_free
                         and code is not None else "") + imod[s][1] for s in systems}}
    if code is not None:
        meta["signals"] = code.counts(sats)
    ref_sys = np.array([systems[k] if o else "" for k, o in zip(ref, ok)])
    return SppSolution(week=np.full(E, week0, np.int64), sow=sow_rcv, r_e=x[:, :3], clk_m=clk, v_e=v_e,
                       clk_drift_m_s=drift, n_used=n_used, gdop=dop[0], pdop=dop[1], hdop=dop[2], vdop=dop[3],
                       tdop=dop[4], sse=r["sse"], threshold=r["thr"], raim=status, residual_m=resid,
                       residual_rate_m_s=resid_r, el=el_all, az=az_all, used=use, excluded=excl, sats=sats,
                       cov_x=cov_x, cov_v=cov_v, meta=meta, clk_sys_m=clk_sys, ref_sys=ref_sys)


def solve_spp_obs(obs, nav, cfg: SppConfig = SppConfig(), std: dict | None = None,
                  dcb=None) -> SppSolution:
    """SPP on a :class:`~deepnav.gnss.rinex_obs.ObsData`: the signals of each system
    chosen by :func:`~deepnav.gnss.spp_signals.select_code_obs` (ionosphere-free where
    ``cfg.iono_free`` and two frequencies are observed), Doppler if present. ``std``
    optional {code: (E,S) m} receiver-reported code sigmas (u-blox ``UbxLog.std``).
    ``dcb`` optional :class:`~deepnav.gnss.dcb.CodeDcb` with a P1-C1 section: GPS C/A
    code made P1-equivalent first (``C1 + c DCB_P1C1``, :func:`~deepnav.gnss.dcb.apply_p1c1`;
    ``meta['dcb']`` lists the satellites corrected and those the table lacks)."""
    dcb_report = None
    if dcb is not None:
        from .dcb import apply_p1c1
        obs, dcb_report = apply_p1c1(obs, dcb)
    week0 = int(obs.week[0]) if obs.n_epochs else 0
    sow = (obs.week - week0) * float(SECONDS_PER_WEEK) + obs.sow
    smooth = cfg.smooth_epochs > 0 and cfg.iono_free
    sats, code = sig.select_code_obs(obs, cfg.systems, dual=cfg.iono_free,
                                     doppler_if=cfg.doppler_if, std=std, with_phase=smooth)
    n_smooth = None
    if smooth:
        import dataclasses

        from .smoothing import hatch_smooth
        dual = code.sig2 >= 0
        ps, n_smooth = hatch_smooth(sow, np.where(dual, code.pr, np.nan), code.phase,
                                    int(cfg.smooth_epochs), code.slip, code.gf)
        code = dataclasses.replace(code, pr=np.where(dual, ps, code.pr))
    prr = code.prr if np.isfinite(code.prr).any() else None
    sol = solve_spp(week0, sow, sats, code.pr, nav, cfg, prr, code=code)
    if dcb_report is not None:
        sol.meta["dcb"] = dict(dcb_report, path=dcb.path)
    if n_smooth is not None:
        d = code.sig2 >= 0
        sol.meta["smoothing"] = {"epochs": int(cfg.smooth_epochs),
                                 "dual_cells": int(d.sum()),
                                 "mean_length": float(n_smooth[d].mean()) if d.any() else 0.0}
    return sol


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
