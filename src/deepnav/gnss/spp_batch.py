"""Batched SPP kernels: Gauss-Newton, RAIM/FDE, DOPs and the Doppler velocity for all
epochs at once (arrays (n, S) and (n, S, P)), the models of :mod:`deepnav.gnss.spp`.

State per epoch ``x = [r_e (3), c dt_1, ..., c dt_K]``: one receiver clock per system
(the inter-system biases, including the GPST-GST and GPST-BDT residual offsets and
receiver hardware delays, are their differences). A system without a used satellite
at an epoch has its clock column empty: the normal matrix gets a unit diagonal there
(the clock stays at its start value and is reported as NaN), and the redundancy is
``n_used - 3 - (systems used)``.

Every iteration works on the epochs not yet converged (a subset gathered by index);
the epochs are independent, so the batch gives the per-epoch results of the old
epoch-by-epoch loop (same models, same stopping rule ``|dx| < 1e-4 m``, same RAIM),
except that every epoch starts from ``x0`` instead of the previous epoch's solution.
"""
from __future__ import annotations

import numpy as np

from ..constants import C_LIGHT, DEG, F_B1I, F_L1, OMEGA_E
from ..earth import dcm_en_enu, ecef_to_geodetic
from . import atmosphere as atm
from .chi2 import chi2_ppf

__all__ = ["RAIM_OK", "RAIM_EXCLUDED", "RAIM_FAIL", "RAIM_UNTESTED", "NO_SOLUTION",
           "IONO_NONE", "IONO_GPS_KLOB", "IONO_BDS_KLOB", "IONO_INFLATE", "Batch", "solve_batch"]

RAIM_OK = 0          # global test passed
RAIM_EXCLUDED = 1    # passed after excluding one or more satellites
RAIM_FAIL = 2        # test failed and exclusion impossible or exhausted
RAIM_UNTESTED = 3    # no redundancy
NO_SOLUTION = 4      # too few usable satellites or no convergence

IONO_NONE = 0        # no ionospheric term (ionosphere-free combination, or iono=False)
IONO_GPS_KLOB = 1    # GPS Klobuchar scaled by (F_L1/f)^2
IONO_BDS_KLOB = 2    # BeiDou Klobuchar scaled by (F_B1I/f)^2
IONO_INFLATE = 3     # no model: zero delay, variance (sigma_z * obliquity * (F_L1/f)^2)^2

_K_SAG = OMEGA_E / C_LIGHT


class Batch:
    """Inputs of the batch solver (E epochs, S satellites; arrays cleaned of NaN where
    ``avail`` is False). pr (E,S) m; rs (E,S,3) m; sclk (E,S) s satellite clock of the
    measurement (group delays applied); freq (E,S) Hz of the iono scaling; imodel (E,S);
    nf (E,S) noise factor on the elevation terms; var_fix (E,S) m^2 additive variance;
    sysk (E,S) clock index of each cell; K clocks; tow (E,) GPST s of week; doy (E,); klob, bklob
    (alpha, beta) or None; prr (E,S) m/s or None, vs (E,S,3), drift (E,S) s/s, rnf (E,S)
    rate noise factor, rvar (E,S) (m/s)^2 additive rate variance."""

    def __init__(self, **kw):
        self.__dict__.update(kw)


def _corrections(b: Batch, cfg, e, X):
    r = X[:, :3]
    lat, lon, h = ecef_to_geodetic(r)
    C = dcm_en_enu(lat, lon)
    d = b.rs[e] - r[:, None, :]
    enu = np.matmul(d, C)
    el = np.arctan2(enu[..., 2], np.hypot(enu[..., 0], enu[..., 1]))
    az = np.mod(np.arctan2(enu[..., 0], enu[..., 1]), 2 * np.pi)
    okp = (np.linalg.norm(r, axis=1) > 6.0e6) & (np.abs(h) < 1e6)
    n, S = el.shape
    iono = np.zeros((n, S))
    var_i = np.zeros((n, S))
    tropo = np.zeros((n, S))
    if okp.any():
        im = np.where(okp[:, None], b.imodel[e], IONO_NONE)
        la, lo = lat[:, None], lon[:, None]
        f = b.freq[e]
        if (im == IONO_GPS_KLOB).any():
            m = im == IONO_GPS_KLOB
            v = atm.klobuchar_delay_m(b.klob[0], b.klob[1], la, lo, az, el, b.tow[e][:, None])
            iono = np.where(m, v * (F_L1 / f) ** 2, iono)
        if (im == IONO_BDS_KLOB).any():
            m = im == IONO_BDS_KLOB
            v = C_LIGHT * atm.bds_klobuchar_delay_s(b.bklob[0], b.bklob[1], la, lo, az, el,
                                                   b.tow[e][:, None] - 14.0)
            iono = np.where(m, v * (F_B1I / f) ** 2, iono)
        if (im == IONO_INFLATE).any():
            m = im == IONO_INFLATE
            s = cfg.iono_sigma_zenith_m * atm.iono_obliquity(el) * (F_L1 / f) ** 2
            var_i = np.where(m, s * s, 0.0)
        if cfg.tropo:
            t = atm.tropo_delay_m(la, h[:, None], el, b.doy[e][:, None], cfg.tropo_mapping)
            tropo = np.where(okp[:, None], t, 0.0)
    corr = -C_LIGHT * b.sclk[e] + iono + tropo
    return el, az, iono, tropo, var_i, corr, okp, C


def _model(b: Batch, cfg, e, X, corr):
    """Predicted pseudoranges (n,S) and Jacobian (n,S,3+K)."""
    r = X[:, :3]
    rs = b.rs[e]
    d = rs - r[:, None, :]
    rho = np.linalg.norm(d, axis=-1)
    u = d / rho[..., None]
    n, S = rho.shape
    sk = b.sysk[e]
    H = np.empty((n, S, 3 + b.K))
    H[..., :3] = -u
    H[..., 3:] = sk[..., None] == np.arange(b.K)
    if cfg.sagnac:
        rho = rho + _K_SAG * (rs[..., 0] * r[:, None, 1] - rs[..., 1] * r[:, None, 0])
        H[..., 0] -= _K_SAG * rs[..., 1]
        H[..., 1] += _K_SAG * rs[..., 0]
    clk = np.take_along_axis(X[:, 3:], sk, axis=1)
    return rho + clk + corr, H


def _variance(b, cfg, e, el, iono, tropo, var_i, okp):
    sel = np.sin(np.clip(el, 1.0 * DEG, None))
    var = b.nf[e] * (cfg.sigma_a_m ** 2 + (cfg.sigma_b_m / sel) ** 2) + cfg.sigma_eph_m ** 2 \
        + (cfg.iono_k * iono) ** 2 + (cfg.tropo_k * tropo) ** 2 + var_i + b.var_fix[e]
    return np.where(okp[:, None], var, 100.0 ** 2)


def _normal(b, e, H, w, use):
    """N (n,P,P), system-present mask (n,K)."""
    N = np.matmul(H.transpose(0, 2, 1), H * w[..., None])
    sk = b.sysk[e]
    present = np.zeros((use.shape[0], b.K), bool)
    for k in range(b.K):
        present[:, k] = (use & (sk == k)).any(1)
    idx = np.arange(b.K) + 3
    N[:, idx, idx] += (~present).astype(float)
    return N, present


def _solve(N, rhs):
    try:
        return np.linalg.solve(N, rhs[..., None])[..., 0], np.ones(len(N), bool)
    except np.linalg.LinAlgError:
        out = np.zeros_like(rhs)
        ok = np.ones(len(N), bool)
        for i in range(len(N)):
            try:
                out[i] = np.linalg.solve(N[i], rhs[i])
            except np.linalg.LinAlgError:
                ok[i] = False
        return out, ok


def _gauss_newton(b, cfg, e, avail, X):
    """Positions for epochs e (n,) with satellite masks avail (n,S) from X (n,P).
    Returns dict with x, ok (n,), use, v, var, H, Ninv, present, el, az."""
    X = X.copy()
    n = len(e)
    conv = np.zeros(n, bool)
    dead = np.zeros(n, bool)
    el_last = np.full(avail.shape, np.nan)
    az_last = np.full(avail.shape, np.nan)
    for _ in range(cfg.max_iter):
        a = np.flatnonzero(~conv & ~dead)
        if a.size == 0:
            break
        ea = e[a]
        el, az, iono, tropo, var_i, corr, okp, _ = _corrections(b, cfg, ea, X[a])
        el_last[a], az_last[a] = el, az
        use = avail[a] & ((el >= cfg.el_mask) | ~okp[:, None])
        pred, H = _model(b, cfg, ea, X[a], corr)
        var = _variance(b, cfg, ea, el, iono, tropo, var_i, okp)
        w = np.where(use, 1.0 / var, 0.0)
        N, present = _normal(b, ea, H, w, use)
        bad = use.sum(1) < 3 + present.sum(1)
        v = np.where(use, b.pr[ea] - pred, 0.0)
        dx, ok = _solve(N, np.matmul((w * v)[:, None, :], H)[:, 0])
        bad |= ~ok
        dead[a[bad]] = True
        g = ~bad
        X[a[g]] += dx[g]
        conv[a[g]] = (np.linalg.norm(dx[g], axis=1) < 1e-4) & okp[g]
    out = dict(x=X, ok=np.zeros(n, bool), use=np.zeros(avail.shape, bool), el=el_last,
               az=az_last, v=np.full(avail.shape, np.nan), var=np.full(avail.shape, np.nan),
               H=None, Ninv=None, present=None)
    a = np.flatnonzero(conv & ~dead)
    P = 3 + b.K
    Hs = np.zeros((n, avail.shape[1], P))
    Ninv = np.full((n, P, P), np.nan)
    present = np.zeros((n, b.K), bool)
    if a.size:
        ea = e[a]
        el, az, iono, tropo, var_i, corr, okp, _ = _corrections(b, cfg, ea, X[a])
        use = avail[a] & (el >= cfg.el_mask)
        pred, H = _model(b, cfg, ea, X[a], corr)
        var = _variance(b, cfg, ea, el, iono, tropo, var_i, okp)
        w = np.where(use, 1.0 / var, 0.0)
        N, pres = _normal(b, ea, H, w, use)
        good = use.sum(1) >= 3 + pres.sum(1)
        try:
            Ni = np.linalg.inv(N)
        except np.linalg.LinAlgError:
            Ni = np.full_like(N, np.nan)
            for i in range(len(N)):
                try:
                    Ni[i] = np.linalg.inv(N[i])
                except np.linalg.LinAlgError:
                    good[i] = False
        ag = a[good]
        out["el"][a], out["az"][a] = el, az
        out["ok"][ag] = True
        out["use"][ag] = use[good]
        out["v"][ag] = np.where(use[good], b.pr[ea[good]] - pred[good], np.nan)
        out["var"][ag] = var[good]
        Hs[ag] = H[good]
        Ninv[ag] = Ni[good]
        present[ag] = pres[good]
    out["H"], out["Ninv"], out["present"] = Hs, Ninv, present
    return out


def solve_batch(b: Batch, cfg, E: int, S: int, avail, x0, warm: bool = True):
    """All epochs: positions with RAIM/FDE and covariances. Returns a dict of per-epoch
    arrays (see :class:`deepnav.gnss.spp.SppSolution`). ``warm``: start every epoch
    from the solution of the first solvable epoch (of the first five) instead of x0."""
    P = 3 + b.K
    e_all = np.arange(E)
    X0 = np.broadcast_to(np.asarray(x0, float), (E, P)).copy()
    live = avail.sum(1) >= 4
    x = np.full((E, P), np.nan)
    status = np.full(E, NO_SOLUTION, np.int64)
    use = np.zeros((E, S), bool)
    excl = np.zeros((E, S), bool)
    el = np.full((E, S), np.nan)
    az = np.full((E, S), np.nan)
    v = np.full((E, S), np.nan)
    var = np.full((E, S), np.nan)
    H = np.zeros((E, S, P))
    Ninv = np.full((E, P, P), np.nan)
    present = np.zeros((E, b.K), bool)
    sse = np.full(E, np.nan)
    thr = np.full(E, np.nan)
    chi = chi2_ppf(1.0 - cfg.p_fa, np.arange(1, S + 2))
    todo = e_all[live]
    av = avail.copy()
    if warm and todo.size > 1:
        # warm start: the first epochs alone from x0, then every epoch from their solution
        # (fewer iterations; the converged result does not depend on the start)
        for e0 in todo[:5]:
            r0 = _gauss_newton(b, cfg, np.array([e0]), avail[[e0]], X0[[e0]])
            if r0["ok"][0]:
                X0[:] = r0["x"][0]
                break
    xs = X0
    for n_excl in range(cfg.max_exclusions + 1):
        if todo.size == 0:
            break
        r = _gauss_newton(b, cfg, todo, av[todo], xs[todo])
        el[todo], az[todo] = r["el"], r["az"]
        ok = r["ok"]
        t_ok = todo[ok]
        x[todo] = r["x"]
        status[todo[~ok]] = NO_SOLUTION
        use[todo], v[todo], var[todo] = r["use"], r["v"], r["var"]
        H[todo], Ninv[todo], present[todo] = r["H"], r["Ninv"], r["present"]
        if t_ok.size == 0:
            break
        w = np.where(use[t_ok], 1.0 / var[t_ok], 0.0)
        s = np.sum(w * np.where(use[t_ok], v[t_ok], 0.0) ** 2, axis=1)
        n_u = use[t_ok].sum(1)
        dof = n_u - 3 - present[t_ok].sum(1)
        sse[t_ok] = s
        thr[t_ok] = np.where(dof > 0, chi[np.clip(dof - 1, 0, None)], np.nan)
        if not cfg.raim:
            status[t_ok] = np.where(dof == 0, RAIM_UNTESTED, RAIM_OK)
            break
        passed = (dof > 0) & (s <= thr[t_ok])
        status[t_ok[dof == 0]] = RAIM_UNTESTED
        status[t_ok[passed]] = RAIM_OK if n_excl == 0 else RAIM_EXCLUDED
        fail = (dof > 0) & ~passed
        cannot = fail & ((n_u - 1 < 3 + present[t_ok].sum(1) + 1) | (n_excl == cfg.max_exclusions))
        status[t_ok[cannot]] = RAIM_FAIL
        redo = t_ok[fail & ~cannot]
        if redo.size == 0:
            break
        # normalized residuals: Cov(v) = W^-1 - H N^-1 H^T
        Hr = H[redo]
        q = np.sum(np.matmul(Hr, Ninv[redo]) * Hr, axis=-1)
        nr = np.abs(v[redo]) / np.sqrt(np.clip(var[redo] - q, 1e-12, None))
        nr = np.where(use[redo], nr, -1.0)
        j = np.argmax(nr, axis=1)
        av[redo, j] = False
        excl[redo, j] = True
        xs = x.copy()
        todo = redo
    return dict(x=x, status=status, use=use & (status != NO_SOLUTION)[:, None], excl=excl,
                el=el, az=az, v=v, var=var, H=H, Ninv=Ninv, present=present, sse=sse, thr=thr)


def dops_batch(H, use, C, ref):
    """(gdop, pdop, hdop, vdop, tdop) (n,) from unweighted H (n,S,P) rows of ``use``;
    C (n,3,3) ENU->ECEF; ref (n,) column of the reference clock."""
    n, S, P = H.shape
    Hl = np.where(use[..., None], H, 0.0).copy()
    Hl[..., :3] = np.matmul(Hl[..., :3], C)
    N = np.matmul(Hl.transpose(0, 2, 1), Hl)
    empty = np.all(Hl == 0.0, axis=1)
    ii = np.arange(P)
    N[:, ii, ii] += empty.astype(float)
    try:
        Q = np.linalg.inv(N)
    except np.linalg.LinAlgError:
        Q = np.full_like(N, np.nan)
        for i in range(n):
            try:
                Q[i] = np.linalg.inv(N[i])
            except np.linalg.LinAlgError:
                pass
    d = np.diagonal(Q, axis1=1, axis2=2)
    tc = d[np.arange(n), ref]
    return (np.sqrt(d[:, :3].sum(1) + tc), np.sqrt(d[:, :3].sum(1)), np.sqrt(d[:, 0] + d[:, 1]),
            np.sqrt(d[:, 2]), np.sqrt(tc))


def velocity_batch(b, cfg, x, use, sel):
    """Doppler velocity and drift for epochs sel (n,) with positions x (n,3) and the
    position's used satellites use (n,S). Returns (y (n,4), cov (n,4,4), resid (n,S))."""
    n = len(sel)
    rs, vs = b.rs[sel], b.vs[sel]
    prr = b.prr[sel]
    m = use & np.isfinite(prr) & np.all(np.isfinite(vs), axis=-1)
    ok = m.sum(1) >= 4
    d = rs - x[:, None, :]
    u = d / np.linalg.norm(d, axis=-1)[..., None]
    vs0 = np.where(m[..., None], vs, 0.0)
    pred0 = np.sum(u * vs0, axis=-1) - C_LIGHT * np.where(m, b.drift[sel], 0.0)
    Hr = np.zeros((n, rs.shape[1], 4))
    Hr[..., :3] = -u
    Hr[..., 3] = 1.0
    if cfg.sagnac:
        pred0 = pred0 + _K_SAG * (vs0[..., 0] * x[:, None, 1] - vs0[..., 1] * x[:, None, 0])
        Hr[..., 0] -= _K_SAG * rs[..., 1]
        Hr[..., 1] += _K_SAG * rs[..., 0]
    w = np.where(m, 1.0 / (cfg.prr_sigma_m_s ** 2 * b.rnf[sel] + b.rvar[sel]), 0.0)
    z = np.where(m, prr - pred0, 0.0)
    N = np.matmul(Hr.transpose(0, 2, 1), Hr * w[..., None])
    N[~ok] = np.eye(4)
    y = np.full((n, 4), np.nan)
    cov = np.full((n, 4, 4), np.nan)
    resid = np.full(m.shape, np.nan)
    if ok.any():
        Ni = np.linalg.inv(N[ok])
        dy = np.einsum("nij,nj->ni", Ni, np.einsum("nsi,ns->ni", Hr[ok], w[ok] * z[ok]))
        y[ok], cov[ok] = dy, Ni
        rr = z[ok] - np.einsum("nsi,ni->ns", Hr[ok], dy)
        resid[ok] = np.where(m[ok], rr, np.nan)
    return y, cov, resid
