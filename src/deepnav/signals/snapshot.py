"""Predicted observables and the coarse-time (snapshot) fix from code phases alone.

Frame ECEF (WGS-84), SI units, GPST. Receiver time ``t`` is the instant of the first
sample of the recording; only an approximate ``t_a`` is known (``dt = t - t_a``).

Predicted pseudorange of satellite i without the receiver clock (m)::

    rho_i(r, t) = |r_s,i(t - tau_i) - r| + (OMEGA_E / c)(x_s y - y_s x)
                  - c (dt_s,i - TGD_i) + I_i + T_i,          tau_i = rho_i / c

(Klobuchar ``I`` from the navigation header, Saastamoinen/Niell ``T``, two light-time
iterations). Predicted Doppler for a receiver at velocity v: ``f_D,i = -rhodot_i / lambda``
with ``rhodot_i`` from :func:`deepnav.gnss.spp.range_rate_model` (satellite clock drift
included; the receiver clock drift is the caller's, common to all satellites).

Coarse-time navigation (after van Diggelen, *A-GPS*, 2009, ch. 4: the code phase
gives the pseudorange modulo one code period; the integer periods are fixed from an
approximate position, and the time error becomes a fifth unknown). With p_i the
received code phase (chips, chip index at t), Lc = c / R_c and Lp = c P (P the code
period), the measurement is::

    rho_i^meas = N_i Lp - p_i Lc                     (N_i integer, unknown)

(a farther satellite sent its signal earlier, so its received code phase is smaller).
Model: ``rho_i^meas = rho_i(r, t_a + dt) + b``, unknowns x = (r (3), b (m), dt (s)),
Jacobian row ``[-u_i + Sagnac terms, 1, rhodot_i]`` with ``rhodot_i`` the range rate of a
fixed receiver (u_i . v_s,i - c ddt_s,i). The integers: a reference satellite k (highest
elevation) gets ``N_k = round((rho_k + p_k Lc) / Lp)``, which fixes the clock estimate
``b_0 = N_k Lp - p_k Lc - rho_k`` (|b_0| <= Lp/2, the common part of every N_i is
absorbed in b); every other ``N_i = round((rho_i + b_0 + p_i Lc) / Lp)``. Gauss-Newton
on the five unknowns, integers re-fixed at the new (r, dt) until they no longer change.

Tolerance: the integers are right while the error of the predicted range *difference*
to the reference satellite stays below Lp/2 = 149.9 km, i.e. while
``|e_r| |u_i - u_k| + |dt| |rhodot_i - rhodot_k| < 149.9 km``; |u_i - u_k| <= 2, so a
position error below ~70 km (and |dt| of seconds) is always safe, larger ones depend on
geometry. Beyond, :func:`coarse_time_fix` tries a grid of starting positions (rings of
``grid_step_m`` around the approximate position out to ``grid_radius_m``, nearest ring
first) and stops at the first solution that passes the residual check (with n = 5, or if
none passes, the smallest-residual one is returned unchecked); accepted only if its residual rms is below
``max_rms_m`` with at least one redundant satellite (n >= 6); with n = 5 there is no
check and the fix is flagged ``checked = False``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from deepnav.constants import C_LIGHT, OMEGA_E
from deepnav.earth import dcm_en_enu, ecef_to_geodetic, geodetic_to_ecef
from deepnav.gnss import atmosphere as atm
from deepnav.gnss.spp import range_rate_model

__all__ = ["Predicted", "predict", "SnapshotFix", "coarse_time_fix"]


@dataclass
class Predicted:
    """Predictions per satellite (n,): ``rho_m`` pseudorange without receiver clock,
    ``rhodot_m_s`` range rate (receiver velocity included), ``doppler_hz``, ``el``/``az``
    (rad), ``r_sat`` (n, 3), ``rhodot_fixed_m_s`` range rate of a fixed receiver, ``valid``."""

    sats: list
    rho_m: np.ndarray
    rhodot_m_s: np.ndarray
    rhodot_fixed_m_s: np.ndarray
    doppler_hz: np.ndarray
    el: np.ndarray
    az: np.ndarray
    u: np.ndarray
    r_sat: np.ndarray
    valid: np.ndarray


def predict(nav, sats, week: int, sow: float, r_e, v_e=(0.0, 0.0, 0.0),
            carrier_hz: float = 1575.42e6, atmosphere: bool = True) -> Predicted:
    """Predicted pseudoranges (no receiver clock), rates and Dopplers at receive time
    (week, sow) for a receiver at ``r_e`` (3,) m moving at ``v_e`` (3,) m/s."""
    r = np.asarray(r_e, dtype=float)
    v = np.asarray(v_e, dtype=float)
    n = len(sats)
    rho = np.full(n, np.nan)
    rr = np.full(n, np.nan)
    rr0 = np.full(n, np.nan)
    el = np.full(n, np.nan)
    az = np.full(n, np.nan)
    u = np.full((n, 3), np.nan)
    rs_all = np.full((n, 3), np.nan)
    lat, lon, h = ecef_to_geodetic(r)
    C = dcm_en_enu(lat, lon)
    klob = nav.klobuchar if atmosphere else None
    doy = 26.0
    for i, sat in enumerate(sats):
        tau = 0.075
        st = None
        for _ in range(3):
            st = nav.sat_state(sat, week, np.array([sow - tau]))
            if not st.valid[0]:
                break
            rs = st.pos_e[0]
            geo = np.linalg.norm(rs - r)
            tau = geo / C_LIGHT + 0.0
        if st is None or not st.valid[0]:
            continue
        rs = st.pos_e[0]
        # Earth rotation during flight (Sagnac), first order
        geo = np.linalg.norm(rs - r) + OMEGA_E / C_LIGHT * (rs[0] * r[1] - rs[1] * r[0])
        d = rs - r
        enu = d @ C
        el[i] = np.arctan2(enu[2], np.hypot(enu[0], enu[1]))
        az[i] = np.mod(np.arctan2(enu[0], enu[1]), 2 * np.pi)
        corr = -C_LIGHT * (st.clk_s[0] - st.tgd_s[0])
        if atmosphere and abs(h) < 1e5 and el[i] > 0.0:
            if klob is not None:
                corr += float(atm.klobuchar_delay_m(klob[0], klob[1], lat, lon, az[i], el[i], sow))
            corr += float(atm.tropo_delay_m(lat, h, el[i], doy))
        rho[i] = geo + corr
        u[i] = d / np.linalg.norm(d)
        rs_all[i] = rs
        drift = np.array([C_LIGHT * st.clk_drift[0]])
        rr[i] = range_rate_model(np.r_[v, 0.0], r, rs[None], st.vel_e, drift)[0][0]
        rr0[i] = range_rate_model(np.zeros(4), r, rs[None], st.vel_e, drift)[0][0]
    return Predicted(list(sats), rho, rr, rr0, -rr * carrier_hz / C_LIGHT, el, az, u, rs_all,
                     np.isfinite(rho))


@dataclass
class SnapshotFix:
    """Coarse-time fix: ``r_e`` (3,) m ECEF, ``clock_m`` b (m, modulo-Lp part), ``dt_s``
    (receive time of the first sample = t_approx + dt), ``residuals_m`` (n,),
    ``integers`` (n,), ``rms_m``, ``n_used``, ``checked`` (redundancy available and rms
    below the limit), ``iterations``, ``start`` (the grid start used, ECEF m)."""

    sats: list
    r_e: np.ndarray
    clock_m: float
    dt_s: float
    week: int
    sow: float
    residuals_m: np.ndarray
    integers: np.ndarray
    rms_m: float
    n_used: int
    checked: bool
    iterations: int
    start: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return bool(np.all(np.isfinite(self.r_e)) and (self.checked or self.n_used == 5))


def _fix_integers(rho, p_lc, lp, ref):
    nk = np.rint((rho[ref] + p_lc[ref]) / lp)
    b0 = nk * lp - p_lc[ref] - rho[ref]
    return np.rint((rho + b0 + p_lc) / lp), b0


def _solve_from(nav, sats, p_lc, lp, week, sow_a, r0, max_iter=20):
    """Gauss-Newton with integer re-fixing from start position r0; returns a dict."""
    r = np.asarray(r0, dtype=float).copy()
    dt = 0.0
    N = None
    b = 0.0
    it = 0
    for outer in range(6):
        pr = predict(nav, sats, week, sow_a + dt, r)
        if not pr.valid.all():
            return None
        ref = int(np.nanargmax(pr.el))
        N_new, b0 = _fix_integers(pr.rho_m, p_lc, lp, ref)
        if N is not None and np.array_equal(N_new, N):
            break
        if N is None:
            b = b0
        N = N_new
        meas = N * lp - p_lc
        for _ in range(max_iter):
            it += 1
            pr = predict(nav, sats, week, sow_a + dt, r)
            if not pr.valid.all():
                return None
            H = np.empty((len(sats), 5))
            H[:, :3] = -pr.u
            H[:, 0] += -OMEGA_E / C_LIGHT * pr.r_sat[:, 1]
            H[:, 1] += OMEGA_E / C_LIGHT * pr.r_sat[:, 0]
            H[:, 3] = 1.0
            H[:, 4] = pr.rhodot_fixed_m_s
            v = meas - (pr.rho_m + b)
            dx, *_ = np.linalg.lstsq(H, v, rcond=None)
            r += dx[:3]
            b += dx[3]
            dt += dx[4]
            if np.linalg.norm(dx[:3]) < 1e-3 and abs(dx[4]) < 1e-6:
                break
            if not np.all(np.isfinite(r)) or np.linalg.norm(r) > 1e8 or abs(dt) > 3600:
                return None
    pr = predict(nav, sats, week, sow_a + dt, r)
    res = (N * lp - p_lc) - (pr.rho_m + b)
    return dict(r=r, b=b, dt=dt, N=N, res=res, it=it)


def coarse_time_fix(nav, sats, code_phase_chips, week: int, sow_approx: float, r_approx,
                    chip_rate: float = 1.023e6, code_len: int = 1023, max_rms_m: float = 50.0,
                    grid_radius_m: float = 0.0, grid_step_m: float = 60e3,
                    max_exclusions: int = 2) -> SnapshotFix:
    """Coarse-time fix from code phases (module docstring). ``code_phase_chips`` (n,) are
    the received code phases at the first sample; (week, sow_approx) the approximate
    receive time; ``r_approx`` (3,) the approximate position. ``grid_radius_m`` > 0 also
    tries starts on rings around it (for approximate positions beyond ~70 km).
    When the residual check fails with n >= 7, each satellite in turn is left out (a
    false acquisition, a wrong code phase) and the best checked subset kept, up to
    ``max_exclusions`` satellites (listed in ``info['excluded']``).
    Raises ValueError with fewer than 5 satellites."""
    fix = _coarse_time_fix(nav, list(sats), code_phase_chips, week, sow_approx, r_approx, chip_rate,
                           code_len, max_rms_m, grid_radius_m, grid_step_m)
    excluded: list = []
    p = list(np.asarray(code_phase_chips, dtype=float))
    cur = list(sats)
    while not fix.checked and len(excluded) < max_exclusions and len(cur) >= 7:
        start = fix.start if np.all(np.isfinite(fix.r_e)) else np.asarray(r_approx, dtype=float)
        trials = []
        for j in range(len(cur)):
            sub = cur[:j] + cur[j + 1:]
            psub = p[:j] + p[j + 1:]
            f = _coarse_time_fix(nav, sub, psub, week, sow_approx, start, chip_rate, code_len, max_rms_m,
                                 grid_radius_m, grid_step_m)
            trials.append((f.rms_m if np.isfinite(f.rms_m) else np.inf, j, f))
        rms, j, f = min(trials, key=lambda x: x[0])
        if not np.isfinite(rms):
            break
        excluded.append(cur[j])
        cur, p, fix = cur[:j] + cur[j + 1:], p[:j] + p[j + 1:], f
    fix.info["excluded"] = excluded
    return fix


def _coarse_time_fix(nav, sats, code_phase_chips, week, sow_approx, r_approx, chip_rate, code_len,
                     max_rms_m, grid_radius_m, grid_step_m) -> SnapshotFix:
    sats = list(sats)
    p = np.asarray(code_phase_chips, dtype=float)
    if len(sats) < 5 or p.size != len(sats):
        raise ValueError(f"coarse-time fix needs >= 5 satellites with code phases, got {len(sats)}")
    lc = C_LIGHT / chip_rate
    lp = C_LIGHT * code_len / chip_rate
    r_a = np.asarray(r_approx, dtype=float)
    starts = [r_a]
    if grid_radius_m > 0.0:
        lat, lon, h = ecef_to_geodetic(r_a)
        C = dcm_en_enu(lat, lon)
        for ring in np.arange(grid_step_m, grid_radius_m + 1.0, grid_step_m):
            m = max(6, int(np.ceil(2 * np.pi * ring / grid_step_m)))
            for a in np.arange(m) * 2 * np.pi / m:
                starts.append(r_a + C @ np.array([ring * np.sin(a), ring * np.cos(a), 0.0]))
    best = None
    for s0 in starts:
        sol = _solve_from(nav, sats, p * lc, lp, week, sow_approx, s0)
        if sol is None:
            continue
        rms = float(np.sqrt(np.mean(sol["res"] ** 2)))
        sol["rms"] = rms
        sol["start"] = s0
        if best is None or rms < best["rms"]:
            best = sol
        if len(sats) >= 6 and rms < max_rms_m:       # nearest consistent start wins
            break
    if best is None:
        nanv = np.full(3, np.nan)
        return SnapshotFix(sats, nanv, np.nan, np.nan, week, np.nan, np.full(len(sats), np.nan),
                           np.zeros(len(sats)), np.nan, len(sats), False, 0, r_a)
    checked = len(sats) >= 6 and best["rms"] < max_rms_m
    t = sow_approx + best["dt"]
    return SnapshotFix(sats, best["r"], float(best["b"]), float(best["dt"]), week, float(t), best["res"],
                       best["N"], best["rms"], len(sats), bool(checked), best["it"], best["start"],
                       info=dict(n_starts=len(starts)))


def ecef_offset(r_e, east_m=0.0, north_m=0.0, up_m=0.0):
    """r_e moved by local ENU offsets (m) -- for tests and grids."""
    lat, lon, h = ecef_to_geodetic(np.asarray(r_e, dtype=float))
    return np.asarray(r_e, dtype=float) + dcm_en_enu(lat, lon) @ np.array([east_m, north_m, up_m])


_ = geodetic_to_ecef
