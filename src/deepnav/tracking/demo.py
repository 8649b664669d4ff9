"""Aided vs unaided carrier tracking under high dynamics (library functions, no CLI).

The deep-coupling argument of the paper: with the navigation solution predicting the
line-of-sight Doppler and Doppler rate, the PLL tracks only the residual (aiding
error), so its bandwidth can be narrowed (less thermal noise) without losing lock
under the vehicle's dynamics. These functions quantify it on a synthetic profile:

* :func:`los_boost_profile` -- range, range rate, range acceleration along the line of
  sight for a boost: jerk ramps the acceleration to ``accel_g`` and back.
* :func:`noisy_aiding` -- aiding = true range rate + white error (at the aiding rate) +
  a slowly varying (first-order Gauss-Markov) bias; Doppler f = -rhodot / lambda.
* :func:`track_profile` -- run one channel through the profile; returns lock verdict.
* :func:`lowest_bandwidth`, :func:`lowest_cn0` -- bisection for the narrowest PLL noise
  bandwidth / weakest signal at which lock is kept through the whole profile.

"Lock kept" means: after ``settle_s`` the channel never declares loss of lock (its
filtered phase-lock indicator cos(2 dphi) never stays below the threshold for
``lost_blocks`` 20-ms blocks) and the true phase error never leaves (-1/4, 1/4) cycle,
i.e. no (half-)cycle slip. Both are checked because a Costas loop can slip by half a
cycle and relock, which the indicator alone cannot see.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from deepnav.constants import C_LIGHT, G0
from deepnav.tracking.channel import (
    Aiding,
    LoopConfig,
    aiding_from_range,
    init_state_from_truth,
    run_channels,
    truth_from_range,
)


@dataclass(frozen=True)
class LosProfile:
    """Line-of-sight kinematics at interval edges t = k T, each (K+1,): m, m/s, m/s^2, m/s^3."""

    T: float
    rho_m: np.ndarray
    rhodot_m_s: np.ndarray
    rhoddot_m_s2: np.ndarray
    jerk_m_s3: np.ndarray


def los_boost_profile(T: float = 1e-3, duration_s: float = 8.0, accel_g: float = 5.0,
                      jerk_g_s: float = 10.0, hold_s: float = 2.0, start_s: float = 1.5,
                      rho0_m: float = 2.2e7, rhodot0_m_s: float = -300.0) -> LosProfile:
    """Boost along the line of sight: jerk +J until a = accel_g g0, hold ``hold_s``, jerk -J
    back to zero, coast. Integrated exactly (piecewise-constant jerk, cubic range)."""
    K = int(round(duration_s / T))
    J = jerk_g_s * G0
    t_ramp = accel_g / jerk_g_s
    t1 = start_s
    t2 = t1 + t_ramp
    t3 = t2 + hold_s
    t4 = t3 + t_ramp
    # piecewise-constant jerk on [t1,t2) +J, [t3,t4) -J; integrate analytically per step
    t = np.arange(K + 1) * T
    j = np.where((t >= t1) & (t < t2), J, 0.0) + np.where((t >= t3) & (t < t4), -J, 0.0)
    rho = np.empty(K + 1)
    v = np.empty(K + 1)
    a = np.empty(K + 1)
    rho[0], v[0], a[0] = rho0_m, rhodot0_m_s, 0.0
    for k in range(K):
        jj = j[k]
        rho[k + 1] = rho[k] + v[k] * T + a[k] * T * T / 2.0 + jj * T ** 3 / 6.0
        v[k + 1] = v[k] + a[k] * T + jj * T * T / 2.0
        a[k + 1] = a[k] + jj * T
    return LosProfile(T, rho, v, a, j)


def noisy_aiding(profile: LosProfile, rng: np.random.Generator, white_m_s: float = 0.05,
                 bias_m_s: float = 0.1, bias_tau_s: float = 20.0, aid_rate_hz: float = 100.0,
                 config: LoopConfig | None = None) -> Aiding:
    """Aiding from the profile with velocity errors: white (sigma ``white_m_s``, redrawn at
    ``aid_rate_hz`` and held) + Gauss-Markov bias (sigma ``bias_m_s``, time constant
    ``bias_tau_s``). The range prediction carries the integral of the bias; the Doppler
    rate is the true range acceleration (an INS predicts it well)."""
    cfg = config or LoopConfig()
    T = profile.T
    K = profile.rho_m.size - 1
    n_hold = max(1, int(round(1.0 / (aid_rate_hz * T))))
    nb = -(-K // n_hold)
    white = np.repeat(rng.standard_normal(nb) * white_m_s, n_hold)[:K]
    phi = np.exp(-T / bias_tau_s)
    drive = rng.standard_normal(K) * bias_m_s * np.sqrt(1.0 - phi * phi)
    bias = np.empty(K)
    b = rng.standard_normal() * bias_m_s
    for k in range(K):
        bias[k] = b
        b = phi * b + drive[k]
    dv = white + bias
    drho = np.concatenate([[0.0], np.cumsum(bias) * T])
    return aiding_from_range(profile.rho_m + drho, profile.rhodot_m_s[:-1] + dv,
                             profile.rhoddot_m_s2[:-1], T, cfg.carrier_hz, cfg.chip_rate)


@dataclass(frozen=True)
class LockResult:
    kept: bool
    declared_loss: bool
    max_abs_phase_err_cyc: float
    min_pld: float


def track_profile(profile: LosProfile, cn0_dbhz: float, config: LoopConfig,
                  rng: np.random.Generator, aiding: Aiding | None = None,
                  settle_s: float = 0.5) -> LockResult:
    """Track one channel through ``profile``; ``aiding`` required iff config.carrier_aiding.

    The loop starts on the truth (phase, frequency, code) at t = 0, reacquisition disabled.
    """
    cfg = replace(config, reacquire=False)
    truth = truth_from_range(profile.rho_m, cn0_dbhz, profile.T, 1.0, cfg.carrier_hz, cfg.chip_rate)
    S = init_state_from_truth(cfg, truth, aiding=aiding if cfg.carrier_aiding else None)
    out = run_channels(truth, S, cfg, rng, aiding if cfg.carrier_aiding else None,
                       diagnostics=True)
    n0 = int(round(settle_s / profile.T))
    dphi = out.diag["dphi_cyc"][n0:, 0]
    pld = out.diag["pld"][n0:, 0]
    m0 = int(round(settle_s * cfg.output_rate_hz))
    declared = bool(np.any(out.lock[m0:, 0] < 0.5))
    mx = float(np.max(np.abs(dphi)))
    return LockResult(kept=(not declared) and mx < 0.25, declared_loss=declared,
                      max_abs_phase_err_cyc=mx, min_pld=float(pld.min()))


def _kept_all(profile, cn0, cfg, seeds, aided, aid_kw):
    for s in seeds:
        ss = np.random.SeedSequence(s).spawn(2)
        aid = noisy_aiding(profile, np.random.default_rng(ss[0]), config=cfg, **aid_kw) if aided else None
        if not track_profile(profile, cn0, cfg, np.random.default_rng(ss[1]), aid).kept:
            return False
    return True


def lowest_bandwidth(profile: LosProfile, cn0_dbhz: float, config: LoopConfig,
                     bn_lo: float = 0.5, bn_hi: float = 40.0, rel_tol: float = 0.03,
                     seeds=(1, 2), aid_kw: dict | None = None, grid_step: float = 1.25) -> float:
    """Narrowest PLL noise bandwidth (Hz) keeping lock for every seed.

    Lock is not monotonic in Bn (too wide a loop loses lock to thermal noise), so a
    geometric grid (ratio ``grid_step``) is scanned upward from ``bn_lo`` to the first
    bandwidth that keeps lock, then refined by bisection against the grid point below.
    ``config.carrier_aiding`` selects the aided case (aiding from :func:`noisy_aiding`
    with ``aid_kw``). Returns ``nan`` if no bandwidth up to ``bn_hi`` keeps lock.
    """
    aided = config.carrier_aiding
    kw = aid_kw or {}
    f = lambda bn: _kept_all(profile, cn0_dbhz, replace(config, pll_bn_hz=bn), seeds, aided, kw)
    prev = None
    bn = bn_lo
    while bn <= bn_hi * (1.0 + 1e-9):
        if f(bn):
            break
        prev = bn
        bn *= grid_step
    else:
        return float("nan")
    if prev is None:
        return float(bn)
    lo, hi = prev, bn
    while hi / lo > 1.0 + rel_tol:
        mid = np.sqrt(lo * hi)
        if f(mid):
            hi = mid
        else:
            lo = mid
    return float(hi)


def lowest_cn0(profile: LosProfile, config: LoopConfig, cn0_lo: float = 10.0,
               cn0_hi: float = 50.0, tol_db: float = 0.25, seeds=(1, 2),
               aid_kw: dict | None = None) -> float:
    """Weakest C/N0 (dB-Hz) at which ``config`` keeps lock for every seed (bisection)."""
    aided = config.carrier_aiding
    kw = aid_kw or {}
    f = lambda c: _kept_all(profile, c, config, seeds, aided, kw)
    if not f(cn0_hi):
        return float("nan")
    if f(cn0_lo):
        return cn0_lo
    lo, hi = cn0_lo, cn0_hi
    while hi - lo > tol_db:
        mid = 0.5 * (lo + hi)
        if f(mid):
            hi = mid
        else:
            lo = mid
    return float(hi)


def aided_vs_unaided(cn0_dbhz: float = 45.0, unaided_bn_hz: float = 18.0,
                     aided_bn_hz: float = 3.0, unaided_T: float = 1e-3, aided_T: float = 1e-2,
                     seeds=(1, 2), profile_kw: dict | None = None) -> dict:
    """Summary numbers for the boost profile (:func:`los_boost_profile` with ``profile_kw``):
    lowest PLL bandwidth keeping lock at ``cn0_dbhz`` and lowest C/N0 keeping lock at the
    nominal bandwidths, for an unaided 3rd-order PLL (coherent interval ``unaided_T``)
    and an aided one (``aided_T``: aiding removes the dynamics, which allows longer
    coherent integration -- part of the benefit of deep coupling)."""
    kw = profile_kw or {}
    pu = los_boost_profile(T=unaided_T, **kw)
    pa = los_boost_profile(T=aided_T, **kw)
    un = LoopConfig(T=unaided_T, pll_order=3, carrier_aiding=False, pll_bn_hz=unaided_bn_hz)
    ai = LoopConfig(T=aided_T, pll_order=3, carrier_aiding=True, pll_bn_hz=aided_bn_hz)
    return {
        "unaided_min_bn_hz": lowest_bandwidth(pu, cn0_dbhz, un, seeds=seeds),
        "aided_min_bn_hz": lowest_bandwidth(pa, cn0_dbhz, ai, seeds=seeds),
        "unaided_min_cn0_dbhz": lowest_cn0(pu, un, seeds=seeds),
        "aided_min_cn0_dbhz": lowest_cn0(pa, ai, seeds=seeds),
        "max_jerk_m_s3": float(np.max(np.abs(pu.jerk_m_s3))),
        "max_accel_m_s2": float(np.max(np.abs(pu.rhoddot_m_s2))),
        "wavelength_m": C_LIGHT / un.carrier_hz,
    }
