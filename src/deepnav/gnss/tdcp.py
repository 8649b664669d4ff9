"""Time-differenced carrier phase (TDCP): receiver displacement between consecutive
epochs from GPS L1 phase (issue 20).

Frame ECEF (WGS-84), units m, s; phase ``L`` in cycles growing with the range
(:mod:`deepnav.gnss.cycle_slips`, ``docs/carrier_phase.md``), ``lambda = c / f_L1``.
Satellite j at receiver tag ``t_k`` (GPST of the receiver clock)::

    lambda L_k = rho_k + c dt_r,k - c dt_s,k + T_k - I_k + M_k + lambda N + e_k
    rho_k      = |r_s,k - r_k| + (OMEGA_E / c)(x_s,k y_k - y_s,k x_k)

``r_s,k`` satellite ECEF at the transmit time ``t_k - P_k / c - dt_s`` (broadcast
ephemeris, :func:`~deepnav.gnss.spp.satellite_states_at_transmit`; the code ``P``
carries the receiver clock, so the transmit time is right whatever ``dt_r``; 1 m of
code error moves it 3 ns, 12 um of satellite motion), ``dt_s`` its clock with the
relativistic correction, ``T`` troposphere, ``I`` the L1 ionospheric *group* delay
(the phase is advanced: ``-I``), ``M`` multipath, ``N`` the integer ambiguity
(constant without a slip). Differencing k-1 -> k (no slip) removes ``N``; with
``r_k = r_{k-1} + dr`` and the model evaluated at ``r_{k-1}`` (``r_approx``)::

    z_j = lambda (L_k - L_{k-1}) - [rho_k(r_{k-1}) - rho_{k-1}(r_{k-1})]
          + c (dt_s,k - dt_s,k-1) - (T_k - T_{k-1})
        = -u_k,j . dr + c d(dt_r) + v_j,        u = (r_s - r) / |r_s - r|

(the Sagnac column ``(OMEGA_E / c)(-y_s, x_s, 0)`` is added to ``-u`` as in
:func:`~deepnav.gnss.spp.pseudorange_model`; two Gauss-Newton steps so the large
``dr`` of a vehicle is handled). The satellite's motion and the change of the line of
sight are in the ``rho`` difference exactly (both epochs evaluated with the *same*
ephemeris record, so a record change adds no jump); the Sagnac term changes by up to
~0.2 m over 30 s (``OMEGA_E/c |v_s x r| dt``) and is modelled, as is the satellite
clock change (tens of m over 30 s). ``T`` is Saastamoinen + Niell at both epochs:
its change is not negligible, 2-3 cm per 30 s at 30 deg elevation, decimetres at 10
deg (the mapping function moves with the elevation); the model error of that change
is a few % of it. Unknowns ``x = [dr (3), c d(dt_r)]``, weighted least squares,
``sigma_j^2 = 2 (a^2 + b^2 / sin^2 el)`` (a 3 mm, b 5 mm) plus
``sigma_add^2`` (10 mm: the unmodelled changes below; the 0759 residuals are
~11 mm rms above 30 deg, 30 mm at 10-30 deg), elevation mask 10 deg.

Neglected (per interval ``dt``, 30 s on the 0759 file):

- ionosphere change ``-dI``: slant TEC moves 0.1-1 TECU/min by day (0.16 m/TECU on
  L1): ~1-8 cm per 30 s at worst, the part common to all satellites going into the
  clock; the L1/L2 geometry-free change ``dGF = (gamma - 1) dI`` (``gamma =
  (f1/f2)^2``) measures it: :func:`iono_change` (``iono='gf'`` removes it, at ~2.5 x
  the phase noise);
- troposphere model error of the change (above); zenith wet change ~0.1 mm/30 s;
- multipath change: static antenna, periods of minutes, <= a few mm per 30 s;
- broadcast orbit/clock error change: the satellite clock's stochastic part
  (``c sigma_y(30 s) 30 s`` ~ 2-5 mm for 2005 Rb/Cs clocks) and the projection of a
  ~1 m orbit error on the line-of-sight change (``|du| ~ 6e-3`` per 30 s: <= 6 mm);
- the error of ``r_approx``: it enters as ``dr_err . (u_k - u_{k-1})``, <= 6 mm per
  30 s per metre of position error (0.2 mm/s per m); phase wind-up (static antenna,
  ~0.1 mm outside yaw manoeuvres), solid tides (~1 mm per 30 s: a true motion),
  Shapiro delay change (um).

RAIM: normalized residual ``|v_j| / (sigma_j sqrt(R_jj))`` (``R = I - H (H^T W H)^-1
H^T W``, the a priori sigma); the worst one above ``raim_k`` (5) is removed and the
epoch pair solved again while >= 5 satellites remain (up to ``max_exclusions``).
"""
from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field

import numpy as np

from ..constants import C_LIGHT, DEG, F_L1, F_L2, SECONDS_PER_WEEK
from ..earth import dcm_en_enu, ecef_to_geodetic
from .atmosphere import tropo_delay_m
from .cycle_slips import FLAG_DOPPLER, FLAG_GAP, FLAG_GF, FLAG_HALF, FLAG_LLI, detect_slips
from .spp import pseudorange_model, satellite_states_at_transmit

__all__ = ["TdcpResult", "tdcp_displacements", "iono_change"]

LAM1, LAM2 = C_LIGHT / F_L1, C_LIGHT / F_L2
GAMMA = (F_L1 / F_L2) ** 2
_BAD = FLAG_LLI | FLAG_HALF | FLAG_GAP | FLAG_DOPPLER | FLAG_GF


@dataclass
class TdcpResult:
    """Per epoch pair (k-1, k), P pairs: ``t`` (P,) GPST s of week of epoch k (week of the
    first epoch), ``dt`` (P,) s, ``dr`` (P,3) ECEF m (NaN unsolved), ``dclk`` (P,) c d(dt_r)
    m, ``rate`` (P,) |dr|/dt m/s, ``rms`` (P,) unweighted residual rms m, ``sats``
    (P tuples) used, ``excluded`` [(t, sat, normalized residual)] by RAIM, ``slipped``
    [(t, sat)] left out for a slip flag."""

    t: np.ndarray
    dt: np.ndarray
    dr: np.ndarray
    dclk: np.ndarray
    rate: np.ndarray
    rms: np.ndarray
    sats: list
    excluded: list = field(default_factory=list)
    slipped: list = field(default_factory=list)

    def rate_rms(self) -> float:
        ok = np.isfinite(self.rate)
        return float(np.sqrt(np.mean(self.rate[ok] ** 2))) if ok.any() else float("nan")


def iono_change(obs) -> np.ndarray:
    """(E-1, S) change of the L1 ionospheric delay between consecutive epochs (m) from the
    geometry-free phase ``GF = lambda1 L1 - lambda2 L2``: ``dI1 = dGF / (gamma - 1)``
    (NaN where L2 or a phase is missing; slips not removed)."""
    gf = LAM1 * obs.obs["L1"] - LAM2 * obs.obs["L2"]
    return np.diff(gf, axis=0) / (GAMMA - 1.0)


def _elevation(r_rx, r_sat):
    lat, lon, h = ecef_to_geodetic(r_rx)
    up = dcm_en_enu(lat, lon)[:, 2]
    d = r_sat - r_rx
    return np.arcsin(d @ up / np.linalg.norm(d, axis=-1)), (lat, h)


def _wls(H, z, sig):
    w = 1.0 / sig
    Hw, zw = H * w[:, None], z * w
    N = Hw.T @ Hw
    x = np.linalg.solve(N, Hw.T @ zw)
    v = z - H @ x
    R = np.eye(len(z)) - Hw @ np.linalg.solve(N, Hw.T)   # redundancy (weighted)
    return x, v, np.abs(v * w) / np.sqrt(np.clip(np.diag(R), 1e-12, None))


def _solve_pair(r0, rs0, rs1, z_lam, corr, sig, raim_k, max_excl):
    """WLS of one pair: r0 (3,) receiver at k-1, rs0/rs1 (n,3) satellite at k-1/k, z_lam (n,)
    lambda dL, corr (n,) ``c d(dt_s) - dT (+ dI)``. Returns (x (4,), v, kept index, dropped
    [(index, w)])."""
    keep = np.arange(len(z_lam))
    dropped = []
    rho0 = pseudorange_model(np.r_[r0, 0.0], rs0, 0.0)[0]
    while True:
        x = np.zeros(4)
        for _ in range(3):
            rho1, H, _ = pseudorange_model(np.r_[r0 + x[:3], 0.0], rs1[keep], 0.0)
            z = z_lam[keep] + corr[keep] - (rho1 - rho0[keep]) - x[3]
            dx, v, w = _wls(H, z, sig[keep])
            x = x + dx
        if len(keep) < 5 or len(dropped) >= max_excl or w.max() <= raim_k:
            return x, v, keep, dropped
        i = int(np.argmax(w))
        dropped.append((int(keep[i]), float(w[i])))
        keep = np.delete(keep, i)


def tdcp_displacements(obs, nav, r_approx, slips=None, elev_mask_deg: float = 10.0,
                       sigma_a: float = 0.003, sigma_b: float = 0.005, sigma_add: float = 0.010,
                       tropo: bool = True, iono: str = "none", raim_k: float = 5.0,
                       max_exclusions: int = 1) -> TdcpResult:
    """TDCP displacement for every pair of consecutive epochs of ``obs`` (ObsData with GPS
    ``L1`` and an L1 code) with ``nav`` broadcast ephemerides (module doc for the model).

    ``r_approx`` (3,) or (E,3) receiver ECEF at each epoch (the linearization point of
    k-1); ``slips`` a :class:`~deepnav.gnss.cycle_slips.SlipResult` (default
    :func:`~deepnav.gnss.cycle_slips.detect_slips` of ``obs``): an L1 cell with any slip
    or gap flag at epoch k drops the satellite from pair (k-1, k). ``iono='gf'`` removes
    the ionosphere change measured by :func:`iono_change` (needs L2). At least 5
    satellites above the mask are needed for a solution (4 unknowns + 1 redundancy)."""
    E, S = obs.n_epochs, len(obs.sats)
    week0 = int(obs.week[0])
    sow = (obs.week - week0) * float(SECONDS_PER_WEEK) + obs.sow
    r_app = np.broadcast_to(np.asarray(r_approx, float), (E, 3))
    gps = np.array([s[0] == "G" for s in obs.sats])
    L1 = np.where(gps[None, :], obs.obs["L1"], np.nan)
    pr = np.where(np.isfinite(L1), obs.pseudorange_l1(), np.nan)
    st = satellite_states_at_transmit(nav, obs.sats, week0, sow, pr)
    t_tx = sow[:, None] - pr / C_LIGHT - st["clk"]
    sl = detect_slips(obs) if slips is None else slips
    bad = (sl.flags[("G", "L1")] & _BAD) > 0
    dI = iono_change(obs) if iono == "gf" else np.zeros((E - 1, S))
    t0 = obs.times()[0].to_datetime() if E else _dt.datetime(2000, 7, 1)
    doy = (t0 - _dt.datetime(t0.year, 1, 1)).total_seconds() / 86400.0 + 1.0
    P = max(E - 1, 0)
    res = TdcpResult(sow[1:].copy(), np.diff(sow), np.full((P, 3), np.nan), np.full(P, np.nan),
                     np.full(P, np.nan), np.full(P, np.nan), [() for _ in range(P)])
    for k in range(1, E):
        ok = np.isfinite(L1[k]) & np.isfinite(L1[k - 1]) & st["valid"][k] & st["valid"][k - 1]
        for j in np.nonzero(ok & bad[k])[0]:
            res.slipped.append((float(sow[k]), obs.sats[j]))
        ok &= ~bad[k] & np.isfinite(dI[k - 1])
        idx = np.nonzero(ok)[0]
        if idx.size == 0:
            continue
        rs1 = st["pos"][k, idx]
        rs0, clk0 = st["pos"][k - 1, idx], st["clk"][k - 1, idx]
        rec0, rec1 = st["rec"][k - 1, idx], st["rec"][k, idx]
        chg = rec0 != rec1                      # same ephemeris record at both epochs
        if chg.any():
            s2 = [nav.state_from_records(rec1[[i]], week0, t_tx[k - 1, idx[i]]) for i in
                  np.nonzero(chg)[0]]
            rs0[chg] = np.array([s.pos_e[0] for s in s2])
            clk0[chg] = np.array([s.clk_s[0] for s in s2])
        el1, (lat, h) = _elevation(r_app[k - 1], rs1)
        el0, _ = _elevation(r_app[k - 1], rs0)
        m = el1 >= elev_mask_deg * DEG
        if m.sum() < 5:
            continue
        idx, rs0, rs1, el0, el1, clk0 = idx[m], rs0[m], rs1[m], el0[m], el1[m], clk0[m]
        corr = C_LIGHT * (st["clk"][k, idx] - clk0) + dI[k - 1, idx]
        if tropo:
            corr -= tropo_delay_m(lat, h, el1, doy) - tropo_delay_m(lat, h, el0, doy)
        sig = np.sqrt(2.0 * (sigma_a ** 2 + sigma_b ** 2 / np.sin(el1) ** 2) + sigma_add ** 2)
        z = LAM1 * (L1[k, idx] - L1[k - 1, idx])
        x, v, keep, drop = _solve_pair(r_app[k - 1], rs0, rs1, z, corr, sig, raim_k,
                                       max_exclusions)
        p = k - 1
        res.dr[p], res.dclk[p] = x[:3], x[3]
        res.rate[p] = np.linalg.norm(x[:3]) / res.dt[p]
        res.rms[p] = float(np.sqrt(np.mean(v ** 2)))
        res.sats[p] = tuple(obs.sats[j] for j in idx[keep])
        res.excluded += [(float(sow[k]), obs.sats[idx[i]], w) for i, w in drop]
    return res
