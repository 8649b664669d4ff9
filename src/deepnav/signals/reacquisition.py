"""Navigation-aided acquisition and reacquisition: search windows from a predicted Doppler
and code phase and their covariance, and the reacquisition-time study (10-s outage at 7 g).

Window (:func:`search_window`): with the predicted code phase p_hat (chips) and Doppler
f_hat (Hz) and their 2x2 covariance P (chips^2, chips Hz, Hz^2), the search covers

    |p - p_hat| <= max(k sqrt(P_pp), min_code_chips),   |f - f_hat| <= max(k sqrt(P_ff), step/2)

(k = 4 by default: a 4-sigma box holds the truth with probability > 0.9999 per axis).
From a navigation solution (:func:`window_sigmas`): with u the unit line of sight, P_r,
P_v the position/velocity covariances (m^2, (m/s)^2) and sigma_b, sigma_d the receiver
clock bias and drift sigmas (m, m/s):

    sigma_p = sqrt(u^T P_r u + sigma_b^2) / L_chip,   sigma_f = sqrt(u^T P_v u + sigma_d^2) / lambda.

Study (:func:`reacquisition_trial`): a satellite is lost for ``outage_s`` while the line
of sight accelerates at ``accel_g`` g (range rho(t) = rho_0 + v_0 t + a t^2 / 2). When it
returns, the receiver searches one 10-ms dwell (10 x 1 ms non-coherent, p_fa 1e-3 per
search) after another on the real-IF samples from the generator until the detection
lands within one chip and one Doppler bin of the truth:

* unaided: Doppler window centred on the last Doppler before the outage, half-width
  ``accel_max_g g outage / lambda`` + one bin (the receiver knows only its dynamics
  bound), the full code period;
* aided: the window of :func:`search_window` around the navigation prediction (the truth
  plus drawn errors of sigma ``nav_sigma_pos_m`` / ``nav_sigma_vel_m_s`` along the LOS).

The time to reacquire is the signal time of the dwells used (k x 10 ms); the compute time
of the searches is reported beside it. A detection elsewhere is a false alarm (counted,
and the search continues).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from deepnav.constants import C_LIGHT, G0
from deepnav.signals.acquisition import GPS_CA, AcqConfig, Signal, acquire
from deepnav.signals.frontend import Recording
from deepnav.signals.generator import quantize, synthesize
from deepnav.tracking.channel import truth_from_range

__all__ = ["search_window", "window_sigmas", "ReacqResult", "reacquisition_trial", "reacquisition_study"]


def window_sigmas(u, P_pos, P_vel, sigma_clock_m: float = 0.0, sigma_drift_m_s: float = 0.0,
                  signal: Signal = GPS_CA) -> tuple[float, float]:
    """(sigma_code_chips, sigma_doppler_hz) from navigation covariances (module docstring)."""
    u = np.asarray(u, dtype=float)
    sp = np.sqrt(u @ np.asarray(P_pos) @ u + sigma_clock_m ** 2) / (C_LIGHT / signal.chip_rate)
    sf = np.sqrt(u @ np.asarray(P_vel) @ u + sigma_drift_m_s ** 2) / (C_LIGHT / signal.carrier_hz)
    return float(sp), float(sf)


def search_window(code_phase_chips: float, doppler_hz: float, cov, k_sigma: float = 4.0,
                  min_code_chips: float = 1.0, doppler_step_hz: float = 250.0, signal: Signal = GPS_CA,
                  **acq) -> AcqConfig:
    """AcqConfig searching the k-sigma box of the prediction (module docstring)."""
    cov = np.asarray(cov, dtype=float)
    half_c = max(k_sigma * np.sqrt(cov[0, 0]), min_code_chips)
    half_f = max(k_sigma * np.sqrt(cov[1, 1]), 0.5 * doppler_step_hz)
    half_f = doppler_step_hz * np.ceil(half_f / doppler_step_hz - 1e-9) if half_f > 0.5 * doppler_step_hz else 0.0
    return AcqConfig(doppler_center_hz=float(doppler_hz), doppler_max_hz=float(half_f),
                     doppler_step_hz=doppler_step_hz, code_center_chips=float(code_phase_chips) % signal.code_len,
                     code_halfwidth_chips=float(min(half_c, 0.5 * signal.code_len)), signal=signal, **acq)


@dataclass
class ReacqResult:
    """One trial: ``time_s`` signal time to reacquire (NaN if not within the dwells),
    ``dwells`` used, ``false_alarms``, ``compute_s`` search time, ``n_cells`` per dwell."""

    time_s: float
    dwells: int
    false_alarms: int
    compute_s: float
    n_cells: int


def reacquisition_trial(rng: np.random.Generator, aided: bool, cn0_dbhz: float, accel_g: float = 7.0,
                        outage_s: float = 10.0, accel_max_g: float = 7.0, nav_sigma_pos_m: float = 10.0,
                        nav_sigma_vel_m_s: float = 0.5, max_dwells: int = 20, dwell_ms: int = 10,
                        fs: float = 4.092e6, fif: float = 1.023e6, prn: int = 7, bits: int = 2,
                        p_fa: float = 1e-3) -> ReacqResult:
    """One outage-and-reacquisition trial (module docstring)."""
    sig = GPS_CA
    lam = C_LIGHT / sig.carrier_hz
    lc = C_LIGHT / sig.chip_rate
    T = 1e-3
    a = accel_g * G0 * rng.choice([-1.0, 1.0])
    v0 = rng.uniform(-600.0, 600.0)
    rho0 = rng.uniform(2.0e7, 2.5e7)
    K = max_dwells * dwell_ms + 2
    t = outage_s + T * np.arange(K + 1)                  # the window after the outage
    rho = rho0 + v0 * t + 0.5 * a * t ** 2
    truth = truth_from_range(rho[:, None], np.array([cn0_dbhz]), T,
                             np.repeat(rng.choice([-1.0, 1.0], size=K // 20 + 1), 20)[:K, None])
    x = synthesize(truth, [prn], fs, fif, T, rng)
    rec = Recording(quantize(x, bits, fs) if bits else x.astype(np.float32), fs, fif)
    f_true = truth.doppler_hz[0, 0]
    tau0 = truth.tau_chips[0, 0] + f_true / sig.carrier_hz * sig.chip_rate * 0.5 * T
    cp_true = (-tau0) % sig.code_len                       # code phase at sample 0
    step = 250.0
    if aided:
        cp_hat = cp_true + rng.normal(0.0, nav_sigma_pos_m) / lc
        f_hat = f_true + rng.normal(0.0, nav_sigma_vel_m_s) / lam
        cov = np.diag([(nav_sigma_pos_m / lc) ** 2, (nav_sigma_vel_m_s / lam) ** 2])
        base = search_window(cp_hat, f_hat, cov, doppler_step_hz=step, noncoherent=dwell_ms, p_fa=p_fa,
                             prns=(prn,))
    else:
        f_last = -v0 / lam
        half = accel_max_g * G0 * outage_s / lam + step
        base = AcqConfig(doppler_center_hz=f_last, doppler_max_hz=step * np.ceil(half / step),
                         doppler_step_hz=step, noncoherent=dwell_ms, p_fa=p_fa, prns=(prn,))
    fa = 0
    t_comp = 0.0
    n_cells = 0
    for d in range(max_dwells):
        cfg = AcqConfig(**{**base.__dict__, "start_s": d * dwell_ms * T})
        t0 = time.perf_counter()
        r = acquire(rec, cfg)
        t_comp += time.perf_counter() - t0
        n_cells = int(r.info["n_cells"])
        if not r.detected[0]:
            continue
        dcp = (r.code_phase_chips[0] - cp_true + 0.5 * sig.code_len) % sig.code_len - 0.5 * sig.code_len
        if abs(dcp) <= 1.0 and abs(r.doppler_coarse_hz[0] - f_true) <= step:
            return ReacqResult((d + 1) * dwell_ms * T, d + 1, fa, t_comp, n_cells)
        fa += 1
    return ReacqResult(float("nan"), max_dwells, fa, t_comp, n_cells)


def reacquisition_study(cn0_list=(30.0, 33.0, 36.0, 40.0), trials: int = 8, seed: int = 1, **kw) -> list[dict]:
    """Aided against unaided over ``trials`` seeded trials per C/N0: rows with the median
    and max time to reacquire (s; NaN rows count as not reacquired), the fraction
    reacquired, false alarms, compute time per dwell and cells per dwell."""
    rng = np.random.default_rng(seed)
    rows = []
    for cn0 in cn0_list:
        for aided in (True, False):
            rs = [reacquisition_trial(rng, aided, cn0, **kw) for _ in range(trials)]
            ts = np.array([r.time_s for r in rs])
            ok = np.isfinite(ts)
            rows.append(dict(cn0_dbhz=cn0, aided=aided, reacquired=float(ok.mean()),
                             median_s=float(np.median(np.where(ok, ts, np.inf))) if ok.any() else float("nan"),
                             max_s=float(ts[ok].max()) if ok.any() else float("nan"),
                             false_alarms=int(sum(r.false_alarms for r in rs)),
                             compute_per_dwell_s=float(np.mean([r.compute_s / r.dwells for r in rs])),
                             cells=int(rs[0].n_cells)))
    return rows
