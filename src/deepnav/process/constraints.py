"""Constraint epochs for a recording: non-holonomic (periodic), zero-velocity and
zero-angular-rate (where the still/static detector says so).

Frames and meaning (the rows themselves are in :mod:`deepnav.estimation.constraints`,
ECEF navigation frame, body axes forward-right-down):

* **NHC** (``[filter] nhc``): a land vehicle has no lateral or vertical velocity in its
  own axes, ``(C_eb^T v_e)_{y,z} = 0 +- nhc_sigma``; applied every ``1 / nhc_rate`` s
  over the whole run (also at rest). Needs the body axes on the vehicle's
  (``[imu] mount_rpy``).
* **ZUPT** (``[filter] zupt``): ``v_e = 0 +- zupt_sigma`` at the samples the detector
  (:func:`deepnav.ins.static_detect.detect_static`) flags *still* — genuinely at rest or
  hand-held still (the ``still`` level tolerates the sway of a hand-held device).
* **ZARU** (``[filter] zaru``): ``w_ib_b - C_eb^T w_ie_e = 0`` (gyro output minus the
  Earth rate is the gyro error), only at samples flagged *static* (genuinely at rest:
  a hand-held device turns slowly, which would be read as gyro drift).

ZUPT and ZARU are thinned to one epoch every ``1 / zupt_rate`` s: consecutive samples
of a still span carry nearly the same information (the constraint error is the
platform's residual motion, correlated from sample to sample), and applying every one
of them would overstate it.

Detector set-up: 1-s windows, per-sample noise sigmas the larger of the declared
densities (``[imu] vrw``, ``arw`` x sqrt(rate)) and the log's own vibration floor
(:func:`deepnav.ins.static_detect.noise_floor`, lower quartile of the 1-s window
deviations), gravity magnitude test at the local normal gravity, mean-rate bound
``3 gyro_bias + Earth rate``.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["constraint_epochs", "still_flags"]


def still_flags(cfg, log, i0: int, lat: float, h: float):
    """(still (N,), static (N,)) bool flags of the samples ``i0:`` of ``log`` (sample ``j``
    of the used span is engine sample ``j + 1``), from the still/static detector."""
    from ..constants import OMEGA_E
    from ..earth import normal_gravity
    from ..ins.static_detect import StaticDetectorConfig, detect_static, noise_floor
    im = cfg.imu
    dth, dvb, dt = log.dtheta_b[i0:], log.dv_b[i0:], log.intervals[i0:]
    r = math.sqrt(float(log.rate_hz))
    fa, fg = noise_floor(dth, dvb, dt, quantile=0.25)
    dcfg = StaticDetectorConfig(accel_sigma=np.maximum(im.vrw * r, fa), gyro_sigma=np.maximum(im.arw * r, fg),
                                g=float(normal_gravity(lat, h)), g_tol=3 * im.accel_bias + 0.05,
                                rate_tol=3 * im.gyro_bias + OMEGA_E)
    det = detect_static(dth, dvb, dt, dcfg)
    return det.still, det.static


def constraint_epochs(cfg, log, i0: int, T: float, lat: float, h: float):
    """:class:`~deepnav.estimation.constraints.ConstraintEpochs` over engine samples
    ``1..N`` (``N = len(log.t) - i0``) for the ``[filter]`` switches ``nhc``, ``zupt``,
    ``zaru`` (module doc), plus counts for the summary; ``(None, {})`` when all are off."""
    from ..estimation.constraints import NHC, ZARU, ZUPT, ConstraintEpochs
    f = cfg.filter
    use_zupt = bool(getattr(f, "zupt", False))
    use_zaru = bool(getattr(f, "zaru", False))
    if not (f.nhc or use_zupt or use_zaru):
        return None, {}
    N = log.dtheta_b.shape[0] - i0
    kind = np.zeros(N + 1, np.int64)
    info = {}
    if f.nhc:
        step = max(1, int(round(1.0 / (f.nhc_rate * T))))
        kind[step::step] |= NHC
        info["nhc_epochs"] = int(np.count_nonzero(kind & NHC))
    if use_zupt or use_zaru:
        still, static = still_flags(cfg, log, i0, lat, h)
        step = max(1, int(round(1.0 / (getattr(f, "zupt_rate", 10.0) * T))))
        sel = np.zeros(N + 1, bool)
        sel[step::step] = True
        if use_zupt:
            m = np.concatenate([[False], still]) & sel
            kind[m] |= ZUPT
            info["zupt_epochs"] = int(m.sum())
            info["still_s"] = float(np.sum(log.intervals[i0:][still]))
        if use_zaru:
            m = np.concatenate([[False], static]) & sel
            kind[m] |= ZARU
            info["zaru_epochs"] = int(m.sum())
            info["static_s"] = float(np.sum(log.intervals[i0:][static]))
    idx = np.flatnonzero(kind)
    idx = idx[idx >= 1]
    return ConstraintEpochs(idx.astype(np.int64), kind[idx]), info
