"""Signal truth and simulation of one deep-coupling run: the signal table on the aiding
grid, the satellites in the launch frame (:class:`InertialSatCache`, compiled light-time
prediction from a filter state), truth + IMU + table (:func:`simulate_deep`). Frames,
units and equations: :mod:`deepnav.deep`."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numba import njit

from ..constants import C_LIGHT, G0
from ..earth import gravitation_nb
from ..estimation._slots import Q_HI, Q_LO, R_HI, R_LO, V_HI, V_LO
from ..frames import ecef_to_eci
from ..gnss.observables import ReceiverTrack, SatelliteCache, simulate_observables
from ..gnss.rxclock import Oscillator
from ..gnss.visibility import VISIBLE, VisibilityConfig
from ..ins._kernels import quat_to_dcm_nb


# ----------------------------------------------------------------------------- signal truth
@dataclass(frozen=True)
class SignalTable:
    """Noise-free signal parameters on the aiding grid t_g = g / rate, g = 0..E-1, per
    satellite (E, S): code and carrier pseudoranges (m), link-budget C/N0 (dB-Hz),
    visibility; data bits (S, nbits) per 20 ms; the observation table (for the clock
    truth used by :func:`deepnav.pipeline.compute_errors`)."""

    rate_hz: float
    sats: tuple
    pr_code: np.ndarray
    pr_phase: np.ndarray
    cn0_dbhz: np.ndarray
    visible: np.ndarray
    bits: np.ndarray
    obs: object

    @property
    def n_epochs(self) -> int:
        return self.pr_code.shape[0]


def signal_table(sim, rng: np.random.Generator, rate_hz: float = 100.0, t_end: float | None = None,
                 sats=None) -> SignalTable:
    """Signal truth of all satellites of the scenario on the aiding grid (module doc).

    ``sim``: a :class:`DeepSim` or :class:`deepnav.pipeline.Simulation` (truth, nav, t0,
    scenario); ``rng`` draws the receiver clock (first) and then the data bits."""
    sc = sim.scenario
    tr = sim.truth
    t_end = tr.t[-1] if t_end is None else min(float(t_end), tr.t[-1])
    n = int(np.floor(t_end / tr.dt + 1e-9)) + 1
    track = ReceiverTrack.from_truth(tr, np.arange(n))
    err = dataclasses.replace(sc.gnss.errors, white_noise=False, multipath=False)
    vis = VisibilityConfig(el_mask=sc.gnss.el_mask, atmosphere_margin_m=sc.gnss.atmosphere_margin_m,
                           boresight_b=sc.gnss.boresight_b, fov_half_angle=sc.gnss.fov_half_angle)
    if sats is None:
        sats = [s for s in sim.nav.satellites() if s[0] in sc.gnss.systems]
    sats = sorted(sats)
    obs = simulate_observables(track, sim.nav, sim.t0, err, rng, rate_hz=rate_hz, sats=sats, vis=vis,
                               keep_invisible=True)
    S = len(sats)
    E = len(obs["k"]) // S
    flags = np.asarray(obs["flags"]).reshape(E, S)
    visible = (flags & VISIBLE) > 0
    keep = visible.any(axis=0)                 # drop satellites never visible in the span
    sel = lambda name: np.asarray(obs[name], float).reshape(E, S)[:, keep]
    pr = sel("pr_m")
    iono = sel("iono_m")
    nbits = int(np.ceil(E / rate_hz / 0.02)) + 2
    bits = np.where(rng.random((int(keep.sum()), nbits)) < 0.5, -1.0, 1.0)
    return SignalTable(float(rate_hz), tuple(np.array(sats)[keep]), np.ascontiguousarray(pr),
                       np.ascontiguousarray(pr - 2.0 * iono), np.ascontiguousarray(sel("cn0_dbhz")),
                       np.ascontiguousarray(visible[:, keep]), bits, obs)


def resample_table(table: SignalTable, rate_hz: float) -> SignalTable:
    """The table on a coarser aiding grid: every m-th epoch of ``table`` for ``rate_hz =
    table.rate_hz / m`` (m integer; the same truth, e.g. 50 Hz for 20-ms intervals);
    ``table`` itself when the rates agree."""
    m = table.rate_hz / float(rate_hz)
    if abs(m - 1.0) < 1e-9:
        return table
    if abs(m - round(m)) > 1e-9 or round(m) < 1:
        raise ValueError(f"signal table rate {table.rate_hz} Hz is not a multiple of the aiding rate {rate_hz} Hz")
    m = int(round(m))
    c = lambda a: np.ascontiguousarray(a[::m])
    return dataclasses.replace(table, rate_hz=float(rate_hz), pr_code=c(table.pr_code), pr_phase=c(table.pr_phase),
                               cn0_dbhz=c(table.cn0_dbhz), visible=c(table.visible))


def _lagrange_weights(x):
    """4-point Lagrange weights on nodes -1, 0, 1, 2 at x (n,) in [0, 1] -> (n, 4)."""
    x = np.asarray(x, float)
    return np.stack([-x * (x - 1) * (x - 2) / 6.0, (x + 1) * (x - 1) * (x - 2) / 2.0,
                     -(x + 1) * x * (x - 2) / 2.0, (x + 1) * x * (x - 1) / 6.0], axis=1)


# --------------------------------------------------------------------- satellites in l frame
class InertialSatCache:
    """Satellite positions/velocities in the launch-inertial frame l on a uniform grid of
    transmit time, cubic-Hermite interpolated (vectorized over satellites), with the
    light-time solution in l for one reception epoch (:meth:`geometry`).

    Built from a :class:`~deepnav.gnss.observables.SatelliteCache` (ECEF, broadcast):
    ``r_i = C_ie(t) r_e``, ``v_i = C_ie(t)(v_e + w_ie x r_e)``, ``r_l = C_li (r_i - r0)``.
    Acceleration = second derivative of the Hermite cubic (the inertial orbit is smooth:
    interpolation error ``h^4 max|r''''| / 384 ~ 1e-8 m`` at h = 5 s).
    """

    def __init__(self, nav, sats, t0, frame, t_start: float, t_end: float, step: float = 5.0):
        self.sats = tuple(sats)
        self.frame = frame
        base = SatelliteCache(nav, self.sats, t0, t_start, t_end, step)
        self.grid, self.step, self.t_first = base.grid, base.step, base.t_first
        S, n = len(self.sats), base.grid.size
        self.pos = np.empty((S, n, 3))
        self.vel = np.empty((S, n, 3))
        for j in range(S):
            r_i, v_i = ecef_to_eci(base.grid, base.pos[j], base.vel[j])
            self.pos[j], self.vel[j] = frame.from_eci(r_i, v_i)
        self.clk, self.drift, self.tgd, self.ok = base.clk, base.drift, base.tgd, base.ok
        self._rows = np.arange(S)

    def states(self, t_tx):
        """(pos (S,3), vel (S,3), acc (S,3), clk (S,), drift (S,), tgd (S,), valid (S,))
        at transmit times t_tx (S,) (one per satellite)."""
        x = (np.asarray(t_tx, float) - self.t_first) / self.step
        i = np.clip(np.floor(x).astype(np.int64), 0, self.grid.size - 2)
        s = (x - i)[:, None]
        h = self.step
        s2, s3 = s * s, s * s * s
        rows = self._rows
        p0, p1, v0, v1 = self.pos[rows, i], self.pos[rows, i + 1], self.vel[rows, i], self.vel[rows, i + 1]
        pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1
        vel = ((6 * s2 - 6 * s) / h) * p0 + (3 * s2 - 4 * s + 1) * v0 + ((-6 * s2 + 6 * s) / h) * p1 \
            + (3 * s2 - 2 * s) * v1
        acc = ((12 * s - 6) / h ** 2) * p0 + ((6 * s - 4) / h) * v0 + ((-12 * s + 6) / h ** 2) * p1 \
            + ((6 * s - 2) / h) * v1
        sv = s[:, 0]
        k0, k1, f0, f1 = self.clk[rows, i], self.clk[rows, i + 1], self.drift[rows, i], self.drift[rows, i + 1]
        sv2, sv3 = sv * sv, sv * sv * sv
        clk = (2 * sv3 - 3 * sv2 + 1) * k0 + (sv3 - 2 * sv2 + sv) * h * f0 + (-2 * sv3 + 3 * sv2) * k1 \
            + (sv3 - sv2) * h * f1
        drift = ((6 * sv2 - 6 * sv) / h) * k0 + (3 * sv2 - 4 * sv + 1) * f0 + ((-6 * sv2 + 6 * sv) / h) * k1 \
            + (3 * sv2 - 2 * sv) * f1
        valid = (x >= 0) & (x <= self.grid.size - 1) & self.ok[rows, i] & self.ok[rows, i + 1]
        return pos, vel, acc, clk, drift, self.tgd[rows, i], valid

    def geometry(self, t: float, r_l, v_l, a_l=None):
        """Light-time solution in l for reception at t (s) by a receiver at r_l, v_l (3,)
        (inertial velocity), a_l (3,) inertial acceleration (or None -> zero).

        Returns dict: rho (S,), u (S,3) satellite minus receiver, rr (S,) range rate (with
        the light-time factor), acc (S,) range acceleration, r_s, v_s, a_s (S,3) at
        transmit, clk, drift, tgd (S,) s, s/s, s; valid (S,); tau (S,) light time."""
        r = np.asarray(r_l, float)
        tau = np.full(len(self.sats), 0.075)
        for _ in range(3):
            ps, vs, as_, clk, drift, tgd, valid = self.states(t - tau)
            tau_new = np.linalg.norm(ps - r, axis=1) / C_LIGHT
            # fixed point on the linearised satellite (contraction |v_s|/c ~ 1e-5)
            tau = tau_new
        ps, vs, as_, clk, drift, tgd, valid = self.states(t - tau)
        d = ps - r
        rho = np.linalg.norm(d, axis=1)
        u = d / rho[:, None]
        dv = vs - np.asarray(v_l, float)
        udv = np.einsum("ij,ij->i", u, dv)
        rr = udv / (1.0 + np.einsum("ij,ij->i", u, vs) / C_LIGHT)
        a = np.zeros(3) if a_l is None else np.asarray(a_l, float)
        acc = np.einsum("ij,ij->i", u, as_ - a) + (np.einsum("ij,ij->i", dv, dv) - udv * udv) / rho
        return dict(rho=rho, u=u, rr=rr, acc=acc, r_s=ps, v_s=vs, a_s=as_, clk=clk, drift=drift,
                    tgd=tgd, valid=valid, tau=tau)

    def geometry_from_nav(self, t: float, nav_s, dv_last, dt: float):
        """Compiled equivalent of :meth:`geometry` for a FilterSession state vector
        ``nav_s`` (q_lb, v, r) with the receiver acceleration from the last velocity
        increment ``dv_last`` (3,) over ``dt``: ``a = C_lb dv/dt + g_l(r)``. Same dict keys
        (without ``u``/``tau``)."""
        S = len(self.sats)
        o, o3 = np.empty((S, 7)), np.empty((S, 3, 3))
        self.geometry_into(t, nav_s, np.ascontiguousarray(dv_last, dtype=float), dt, o, o3)
        return dict(rho=o[:, 0], rr=o[:, 1], acc=o[:, 2], clk=o[:, 3], drift=o[:, 4], tgd=o[:, 5],
                    valid=o[:, 6] > 0.5, r_s=o3[:, 0], v_s=o3[:, 1], a_s=o3[:, 2])

    def geometry_into(self, t: float, nav_s, dv_last, dt: float, out_s, out3) -> None:
        """:meth:`geometry_from_nav` written into ``out_s (S, 7)`` (rho, rr, acc, clk, drift,
        tgd, valid) and ``out3 (S, 3, 3)`` (r_s, v_s, a_s), no allocation (the loop's path)."""
        if not hasattr(self, "_ok_c"):
            self._ok_c = np.ascontiguousarray(self.ok)
            f = self.frame
            self._fr = (np.ascontiguousarray(f.r0_e), np.ascontiguousarray(f.C_il), np.ascontiguousarray(f.C_li))
        _predict_nb(self.pos, self.vel, self.clk, self.drift, self.tgd, self._ok_c, self.t_first, self.step,
                    float(t), nav_s, dv_last, float(dt), *self._fr, out_s, out3)


@njit(cache=True)
def _predict_nb(pos, vel, clk_t, drift_t, tgd_t, ok_t, t_first, step, t, nav_s, dv_last, dt,
                r0_e, C_il, C_li, out_s, out3):
    """Compiled :meth:`InertialSatCache.geometry` for the receiver state of the filter.

    nav_s: the FilterSession state vector (estimation._slots: q_lb scalar-first Q, v V, r R);
    receiver acceleration ``a = C_lb dv_last/dt + C_li g(r0 + C_il r)``. Outputs per
    satellite: out_s (S, 7) = rho, rr, acc, clk, drift, tgd, valid; out3 (S, 3, 3) =
    r_s, v_s, a_s."""
    C = np.empty((3, 3))
    quat_to_dcm_nb(nav_s[Q_LO:Q_HI], C)
    v = nav_s[V_LO:V_HI]
    r = nav_s[R_LO:R_HI]
    ri = np.empty(3)
    for a_ in range(3):
        ri[a_] = r0_e[a_] + C_il[a_, 0] * r[0] + C_il[a_, 1] * r[1] + C_il[a_, 2] * r[2]
    gx, gy, gz = gravitation_nb(ri[0], ri[1], ri[2])
    acc_rx = np.empty(3)
    for a_ in range(3):
        acc_rx[a_] = (C[a_, 0] * dv_last[0] + C[a_, 1] * dv_last[1] + C[a_, 2] * dv_last[2]) / dt \
            + C_li[a_, 0] * gx + C_li[a_, 1] * gy + C_li[a_, 2] * gz
    S = pos.shape[0]
    n = pos.shape[1]
    h = step
    ps = np.empty(3)
    vs = np.empty(3)
    as_ = np.empty(3)
    for j in range(S):
        tau = 0.075
        for it in range(4):
            x = (t - tau - t_first) / h
            i = int(np.floor(x))
            i = max(i, 0)
            i = min(i, n - 2)
            sg = x - i
            s2 = sg * sg
            s3 = s2 * sg
            h00, h10, h01, h11 = 2*s3 - 3*s2 + 1, s3 - 2*s2 + sg, -2*s3 + 3*s2, s3 - s2
            d00, d10, d01, d11 = (6*s2 - 6*sg) / h, 3*s2 - 4*sg + 1, (-6*s2 + 6*sg) / h, 3*s2 - 2*sg
            e00, e10, e01, e11 = (12*sg - 6) / (h*h), (6*sg - 4) / h, (-12*sg + 6) / (h*h), (6*sg - 2) / h
            rho2 = 0.0
            for a_ in range(3):
                p0, p1 = pos[j, i, a_], pos[j, i + 1, a_]
                w0, w1 = vel[j, i, a_], vel[j, i + 1, a_]
                ps[a_] = h00 * p0 + h10 * h * w0 + h01 * p1 + h11 * h * w1
                vs[a_] = d00 * p0 + d10 * w0 + d01 * p1 + d11 * w1
                as_[a_] = e00 * p0 + e10 * w0 + e01 * p1 + e11 * w1
                rho2 += (ps[a_] - r[a_]) ** 2
            if it < 3:
                tau = np.sqrt(rho2) / 299792458.0
        rho = np.sqrt(rho2)
        udv = 0.0
        uvs = 0.0
        uda = 0.0
        dv2 = 0.0
        for a_ in range(3):
            u = (ps[a_] - r[a_]) / rho
            dva = vs[a_] - v[a_]
            udv += u * dva
            uvs += u * vs[a_]
            uda += u * (as_[a_] - acc_rx[a_])
            dv2 += dva * dva
            out3[j, 0, a_] = ps[a_]
            out3[j, 1, a_] = vs[a_]
            out3[j, 2, a_] = as_[a_]
        k0, k1, f0, f1 = clk_t[j, i], clk_t[j, i + 1], drift_t[j, i], drift_t[j, i + 1]
        out_s[j, 0] = rho
        out_s[j, 1] = udv / (1.0 + uvs / 299792458.0)
        out_s[j, 2] = uda + (dv2 - udv * udv) / rho
        out_s[j, 3] = h00 * k0 + h10 * h * f0 + h01 * k1 + h11 * h * f1
        out_s[j, 4] = d00 * k0 + d10 * f0 + d01 * k1 + d11 * f1
        out_s[j, 5] = tgd_t[j, i]
        ok = (x >= 0.0) and (x <= n - 1) and ok_t[j, i] and ok_t[j, i + 1]
        out_s[j, 6] = 1.0 if ok else 0.0


# ----------------------------------------------------------------------------- simulation
@dataclass(frozen=True)
class DeepSim:
    """Truth, IMU output, broadcast ephemeris and signal truth of one run (filter side sees
    only ``imu`` and ``nav``; ``table`` drives the correlators)."""

    scenario: object
    truth: object
    imu: object
    nav: object
    t0: object
    table: SignalTable
    seed: object

    @property
    def obs(self):                      # for pipeline.compute_errors (receiver clock truth)
        return self.table.obs


#: Receiver oscillator assumed for deep coupling. The project's TCXO model (h0 = 2e-19)
#: has a white-frequency noise of 0.95 m/s rms over 10 ms (Allan deviation 3e-9 at 10 ms):
#: no 3-Hz carrier loop follows that (phase jitter ~0.2 cycle rms), and even a 15-Hz loop
#: slips. Deep coupling with narrow loops presupposes a low-phase-noise reference, so the
#: deep studies use this one (sigma_y(1 s) = 1e-11, an ordinary good OCXO) unless told
#: otherwise; ``simulate_deep(..., oscillator=TCXO)`` reproduces the failure.
OCXO_LOW_NOISE = Oscillator("OCXO low phase noise", 2e-22, 2e-22, 4e-23)


def simulate_deep(sc, seed=None, t_end: float | None = None, rate_hz: float = 100.0,
                  oscillator: Oscillator | None = OCXO_LOW_NOISE, g_sensitivity=None) -> DeepSim:
    """Truth + IMU (the pipeline's streams for ``seed``) + signal table over [0, t_end].

    ``oscillator`` replaces the scenario's receiver oscillator (None: keep the scenario's);
    the filter's clock process noise is set to the same Allan parameters in
    :func:`run_deep` (``DeepSim.oscillator``).

    ``g_sensitivity`` (3,) (fractional frequency per g, along the body axes x, y, z; None:
    none): the crystal's acceleration sensitivity, truth only (the filter does not model
    it). The oscillator feels the specific force, so its fractional frequency gains
    ``y_g(t) = Gamma . f_b(t) / g0`` and the receiver clock bias ``x_g(t) = int_0^t y_g dt``
    (trapezoid on the IMU grid, linear to the table epochs): every code and carrier
    pseudorange gains ``c x_g``, every rate ``c y_g``, and the clock truth used for the
    clock errors (``rx_clk_s``, ``rx_clk_drift``) gains the same. Typical values: 1e-9/g
    (TCXO, ordinary OCXO) to 1e-10/g (SC-cut OCXO), 1e-11/g with vibration isolation."""
    from .. import pipeline as pl
    from ..imu import draw_errors, simulate_imu
    from ..time import GpsTime
    g = pl.seed_streams(sc.seed if seed is None else seed)
    truth = pl.make_truth(sc)
    errors = draw_errors(sc.imu, g["imu_errors"])
    imu = simulate_imu(truth.t[1:], truth.dtheta_b, truth.dv_b, truth.dt, sc.imu, errors, g["imu_noise"])
    t0 = GpsTime.from_datetime(sc.gnss.start, "gpst")
    nav = pl.make_nav(sc, t0)
    if oscillator is not None:
        err = dataclasses.replace(sc.gnss.errors, clock=dataclasses.replace(sc.gnss.errors.clock,
                                                                             oscillator=oscillator))
        sc = dataclasses.replace(sc, gnss=dataclasses.replace(sc.gnss, errors=err))
    partial = DeepSim(sc, truth, imu, nav, t0, None, seed)
    table = signal_table(partial, g["gnss"], rate_hz, t_end)
    if g_sensitivity is not None:
        table = _apply_g_sensitivity(table, truth, np.asarray(g_sensitivity, float))
    return dataclasses.replace(partial, table=table)


def _apply_g_sensitivity(table: SignalTable, truth, gamma) -> SignalTable:
    """Receiver-clock acceleration sensitivity added to the signal table (simulate_deep)."""
    from ..gnss.observables import ObservationTable
    if gamma.shape != (3,) or not np.isfinite(gamma).all():
        raise ValueError(f"g_sensitivity: expected 3 finite values (1/g per body axis), got {gamma!r}")
    y = truth.f_b @ gamma / G0                                   # (N+1,) s/s
    x = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(truth.t))])
    tg = np.arange(table.n_epochs) / table.rate_hz
    dx = C_LIGHT * np.interp(tg, truth.t, x)[:, None]
    cols = dict(table.obs.columns)
    ts = np.asarray(cols["t_s"], float)
    cols["rx_clk_s"] = np.asarray(cols["rx_clk_s"], float) + np.interp(ts, truth.t, x)
    cols["rx_clk_drift"] = np.asarray(cols["rx_clk_drift"], float) + np.interp(ts, truth.t, y)
    obs = ObservationTable(cols, table.obs.t0, {**table.obs.meta, "g_sensitivity_per_g": gamma.tolist()})
    return dataclasses.replace(table, pr_code=np.ascontiguousarray(table.pr_code + dx),
                               pr_phase=np.ascontiguousarray(table.pr_phase + dx), obs=obs)
