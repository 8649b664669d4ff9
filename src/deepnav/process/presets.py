"""Platform and sensor-grade presets of a processing run, and their inference from the data.

A recording's config need only describe the data (columns, units, time scale, mounting);
what the platform and the sensor class imply comes from two presets:

``[imu] grade`` — a documented 1-sigma error model of the filter, datasheet-class values
(turn-on bias, scale factor, misalignment, white noise, in-run bias instability as a
first-order Gauss-Markov sigma with its correlation time). Consumer: phone / wearable
MEMS (gyro bias 0.1-0.3 deg/s, accelerometer 10-30 mg, the issue's class); industrial:
ADIS1646x-class MEMS; tactical: FOG / high-end MEMS; navigation: ring-laser class.

===========  =========  ==========  ========  ========  ==============  ==============  =========  =========  ======
grade        gyro bias  accel bias  gyro sf   accel sf  misalignment    ARW             VRW        gyro BI    acc BI
===========  =========  ==========  ========  ========  ==============  ==============  =========  =========  ======
consumer     0.3 deg/s  30 mg       1 %       1 %       1 deg           0.5 deg/rt(h)   0.2 m/s/   36 deg/h   0.5 mg
                                                                                         rt(h)
industrial   50 deg/h   5 mg        0.2 %     0.2 %     0.2 deg         0.15            0.05       5 deg/h    0.05 mg
tactical     1 deg/h    1 mg        300 ppm   300 ppm   0.05 deg        0.05            0.03       0.3 deg/h  0.03 mg
navigation   0.01 deg/h 0.05 mg     50 ppm    50 ppm    10 arcsec       0.002           0.005      0.003 deg/h 0.01 mg
===========  =========  ==========  ========  ========  ==============  ==============  =========  =========  ======

Correlation times of the bias instability: 100 s (consumer), 300 s (industrial), 600 s
(tactical), 3600 s (navigation). State layout: ``sf29`` (biases, scale factors and the
gyro cross-axis terms) for consumer sensors — a 1 % gyro scale factor turns every full
turn of a walk into 3.6 deg of heading error, and a hand turns the device about every
axis, so 1 deg of cross-axis coupling leaks the other rates into the heading —, ``sf23``
(biases and scale factors) for industrial, ``bias17`` for tactical and navigation grades. Each grade also bounds the noise adaptation of
:mod:`deepnav.process.adapt` (``bi_max_factor``: the bias-instability sigmas may grow
up to that factor; the white noise up to x4 without a WARNING).

``[run] platform`` — what the platform implies for the initialisation and the
constraints:

* ``pedestrian``: heading unknown (``init.heading = "search"``: the device need not face
  the walking direction), ``min_speed`` 0.5 m/s, ``static_speed`` 0.3 m/s,
  ``min_static`` 5 s, no non-holonomic constraint;
* ``vehicle``: heading search (any mounting yaw), ``min_speed`` 1 m/s, non-holonomic
  constraint on (body axes = vehicle axes: the mounting must be declared);
* ``aircraft``: heading search, ``min_speed`` 10 m/s, no NHC;
* ``static``: ``init.mode = "static"``, gyrocompass heading, zero-velocity and
  zero-angular-rate updates where the detector says so.

Any key the config sets explicitly wins over both presets (the presets fill in only the
keys the user did not write). An inferred platform sets no constraint (NHC, ZUPT, ZARU):
those need the user's word. Given neither, both are inferred (:func:`infer_platform`,
:func:`infer_grade`) and the summary line says what was chosen and from what.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..constants import ARCSEC, DEG, DEG_PER_H, MG, PPM

__all__ = ["GRADES", "PLATFORMS", "GradePreset", "apply_presets", "infer_grade", "infer_platform"]


@dataclasses.dataclass(frozen=True)
class GradePreset:
    """1-sigma filter error model of a sensor class (SI; module table)."""

    gyro_bias: float
    accel_bias: float
    gyro_sf: float
    accel_sf: float
    gyro_mis: float
    accel_mis: float
    arw: float
    vrw: float
    gyro_bi: float
    accel_bi: float
    bi_tau: float
    bi_max_factor: float         # noise adaptation: bias-instability sigmas may grow up to x this
    layout: str = "bias17"       # the filter's state layout for this class (scale factors where they matter)

    def imu_keys(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name not in ("bi_max_factor", "layout")}


_SQH = DEG / 60.0                 # deg/sqrt(h) -> rad/sqrt(s)
GRADES: dict[str, GradePreset] = {
    "consumer": GradePreset(0.3 * DEG, 30 * MG, 1e-2, 1e-2, 1.0 * DEG, 1.0 * DEG, 0.5 * _SQH, 0.2 / 60.0,
                            36 * DEG_PER_H, 0.5 * MG, 100.0, 3.0, "sf29"),
    "industrial": GradePreset(50 * DEG_PER_H, 5 * MG, 2e-3, 2e-3, 0.2 * DEG, 0.2 * DEG, 0.15 * _SQH, 0.05 / 60.0,
                              5 * DEG_PER_H, 0.05 * MG, 300.0, 3.0, "sf23"),
    "tactical": GradePreset(1 * DEG_PER_H, 1 * MG, 300 * PPM, 300 * PPM, 0.05 * DEG, 0.05 * DEG, 0.05 * _SQH,
                            0.03 / 60.0, 0.3 * DEG_PER_H, 0.03 * MG, 600.0, 3.0),
    "navigation": GradePreset(0.01 * DEG_PER_H, 0.05 * MG, 50 * PPM, 50 * PPM, 10 * ARCSEC, 10 * ARCSEC,
                              0.002 * _SQH, 0.005 / 60.0, 0.003 * DEG_PER_H, 0.01 * MG, 3600.0, 3.0),
}
_GRADE_ORDER = ("navigation", "tactical", "industrial", "consumer")

# (section, key) -> value, SI
PLATFORMS: dict[str, dict[tuple[str, str], object]] = {
    "pedestrian": {("init", "heading"): "search", ("init", "min_speed"): 0.5, ("init", "static_speed"): 0.3,
                   ("init", "min_static"): 5.0, ("filter", "nhc"): False},
    "vehicle": {("init", "heading"): "search", ("init", "min_speed"): 1.0, ("init", "static_speed"): 0.3,
                ("filter", "nhc"): True},
    "aircraft": {("init", "heading"): "search", ("init", "min_speed"): 10.0, ("init", "static_speed"): 0.5,
                 ("filter", "nhc"): False},
    "static": {("init", "mode"): "static", ("init", "heading"): "gyrocompass", ("filter", "nhc"): False,
               ("filter", "zupt"): True, ("filter", "zaru"): True},
}


def infer_platform(speed, height=None) -> tuple[str, str]:
    """Platform from the GNSS speed profile (m/s, (E,) with NaN where unknown) and heights
    (m): ``static`` when the 95th percentile speed is below 0.3 m/s; ``aircraft`` above 60
    m/s (p95) or a height span over 300 m; ``pedestrian`` below 3 m/s; ``vehicle``
    otherwise. Percentiles, not maxima: a single-point speed spikes. Returns (platform, why)."""
    s = np.asarray(speed, float)
    s = s[np.isfinite(s)]
    if s.size < 3:
        return "vehicle", "too few GNSS speeds to tell (vehicle assumed)"
    p95 = float(np.percentile(s, 95))
    hs = np.asarray(height, float) if height is not None else np.zeros(0)
    hs = hs[np.isfinite(hs)]
    dh = float(np.percentile(hs, 98) - np.percentile(hs, 2)) if hs.size > 3 else 0.0
    why = f"GNSS speed p95 {p95:.2f} m/s, height span {dh:.0f} m"
    if p95 < 0.3:
        return "static", why
    if p95 > 60.0 or dh > 300.0:
        return "aircraft", why
    if p95 < 3.0:
        return "pedestrian", why
    return "vehicle", why


def infer_grade(dtheta_b, dv_b, dt) -> tuple[str, str]:
    """Sensor grade from the log itself, over its quietest 1-s windows (the lower decile
    of the rate's window standard deviations): the noise there as an angle random walk,
    ``ARW = sigma sqrt(dt)`` (axis median), and the magnitude of the mean rate there,
    ``|w_bar|`` (median over those windows: gyro bias + Earth rate + whatever motion is
    left). The grade is the best one whose preset ARW is at least 0.7 x the measured and
    whose bias allowance, ``2 gyro_bias + Earth rate`` (2 sigma: the quietest seconds also
    carry noise and residual motion), covers ``|w_bar|``: a sensor whose
    quietest second still turns at 0.1 deg/s is not tactical whatever its noise (vibration,
    tremor and motion raise both figures, so the choice errs toward the rougher class, the
    safe side for the filter's model). Returns (grade, why)."""
    from ..constants import OMEGA_E
    dts = np.broadcast_to(np.asarray(dt, float), (len(dtheta_b),))
    W = max(2, int(round(1.0 / float(np.median(dts)))))
    m = len(dts) // W
    if m < 1:
        return "consumer", "log shorter than 1 s (consumer assumed)"
    w = (np.asarray(dtheta_b)[: m * W] / dts[: m * W, None]).reshape(m, W, 3)
    sd = np.median(w.std(axis=1, ddof=1), axis=1)
    quiet = sd <= np.quantile(sd, 0.1)
    arw = float(np.median(sd[quiet])) * math.sqrt(float(np.median(dts)))
    wbar = float(np.median(np.linalg.norm(w[quiet].mean(axis=1), axis=1)))
    why = f"gyro noise floor {arw / _SQH:.3f} deg/sqrt(h), mean rate {wbar / DEG_PER_H:.0f} deg/h in the quietest seconds"
    for g in _GRADE_ORDER:
        p = GRADES[g]
        if p.arw >= 0.7 * arw and 2 * p.gyro_bias + OMEGA_E >= wbar:
            return g, why
    return "consumer", why


CONSTRAINT_KEYS = ("nhc", "zupt", "zaru")


def apply_presets(cfg, platform: str, grade: str, declared: bool = True):
    """``cfg`` (:class:`~deepnav.process.config.ProcessConfig`) with the preset values of
    ``platform`` and ``grade`` for every key the config did not set itself
    (``cfg.explicit``, ``"section.key"`` strings). An inferred platform (``declared``
    False) sets the initialisation keys only, never a constraint (NHC, ZUPT, ZARU): a
    constraint needs the user's word that it holds (the mounting of a vehicle, a static
    antenna). Returns the new config."""
    ex = set(getattr(cfg, "explicit", ()) or ())
    imu = {k: v for k, v in GRADES[grade].imu_keys().items() if f"imu.{k}" not in ex}
    init, filt = {}, {}
    if "filter.layout" not in ex:
        filt["layout"] = GRADES[grade].layout
    for (sec, key), v in PLATFORMS[platform].items():
        if f"{sec}.{key}" in ex or (not declared and key in CONSTRAINT_KEYS):
            continue
        (init if sec == "init" else filt)[key] = v
    return dataclasses.replace(cfg, imu=dataclasses.replace(cfg.imu, **imu),
                               init=dataclasses.replace(cfg.init, **init),
                               filter=dataclasses.replace(cfg.filter, **filt), platform=platform, grade=grade)


def resolve_presets(cfg, log, spp):
    """The run's platform and grade: the config's, else inferred (``spp``: the single-point
    or external fixes at the GNSS epochs, ``valid``, ``r_e`` (E,3), ``v_e`` (E,3); ``log``
    the IMU log). Returns (config with the presets applied, summary dict)."""
    from ..earth import ecef_to_geodetic
    info = {}
    platform, grade = cfg.platform, cfg.grade
    if platform:
        info["platform"] = {"value": platform, "source": "config"}
    else:
        ok = np.asarray(spp.valid, bool) & np.all(np.isfinite(spp.r_e), 1)
        v = np.where(ok[:, None], spp.v_e, np.nan)
        h = ecef_to_geodetic(spp.r_e[ok])[2] if ok.any() else np.zeros(0)
        platform, why = infer_platform(np.linalg.norm(v, axis=1), h)
        info["platform"] = {"value": platform, "source": "inferred", "why": why}
    if grade:
        info["grade"] = {"value": grade, "source": "config"}
    else:
        grade, why = infer_grade(log.dtheta_b, log.dv_b, log.intervals)
        info["grade"] = {"value": grade, "source": "inferred", "why": why}
    out = apply_presets(cfg, platform, grade, declared=bool(cfg.platform))
    kept = sorted(k for k in getattr(cfg, "explicit", ()) if k.split(".")[1] in
                  set(GRADES[grade].imu_keys()) | {kk for _, kk in PLATFORMS[platform]})
    info["explicit_overrides"] = kept
    return out, info


def presets_line(info: dict) -> str:
    """The summary line: what was chosen and from what."""
    p, g = info.get("platform", {}), info.get("grade", {})

    def one(name, d):
        s = f"{name} {d.get('value')} ({d.get('source')}"
        return s + (f": {d['why']})" if d.get("why") else ")")
    line = "  presets: " + one("platform", p) + ", " + one("grade", g)
    cm = info.get("clock_model")
    if cm and cm["clk_hm2"] != cm["default_clk_hm2"]:
        line += (f"; receiver clock h_-2 {cm['clk_hm2']:.2g} from the SPP clock drift (ramps {cm['drift_rate_rms_m_s2']:.3f}"
                 f" m/s^2 rms; default {cm['default_clk_hm2']:.2g})")
    if info.get("explicit_overrides"):
        line += "; config keys kept over the presets: " + ", ".join(info["explicit_overrides"])
    return line


def clock_model_from_spp(sow, drift_m_s, default_hm2: float, window_s: float = 10.0, cover_s: float = 10.0):
    """Receiver-oscillator random-walk level ``h_-2`` from the single-point clock drift
    (m/s, (E,) at GPS seconds ``sow``): a consumer receiver's TCXO warming in a hand ramps
    its drift by a tenth of a m/s per second, far beyond a textbook TCXO (``h_-2`` 2e-20).

    Model: the filter's drift is a random walk of PSD ``q2 = c^2 2 pi^2 h_-2``
    ((m/s)^2/s); a drift ramp of rate ``a`` (m/s^2) is covered over ``cover_s`` when
    ``q2 cover_s >= (a cover_s)^2``, i.e. ``q2 = a^2 cover_s``. ``a`` is the rms of the
    least-squares slopes of the drift over consecutive ``window_s`` windows (each needs 5
    epochs), so single-epoch Doppler noise does not enter. Returns (h_-2, a_rms m/s^2):
    the larger of ``default_hm2`` and the estimate, capped at 1e-17 (a_rms NaN: too few
    epochs, the default kept)."""
    from ..constants import C_LIGHT
    t = np.asarray(sow, float)
    d = np.asarray(drift_m_s, float)
    ok = np.isfinite(t) & np.isfinite(d)
    t, d = t[ok], d[ok]
    slopes = []
    if t.size >= 5:
        k = 0
        while k < t.size:
            m = (t >= t[k]) & (t < t[k] + window_s)
            if m.sum() >= 5:
                tt = t[m] - t[m].mean()
                slopes.append(float(np.sum(tt * (d[m] - d[m].mean())) / np.sum(tt ** 2)))
            k = int(np.searchsorted(t, t[k] + window_s))
    if len(slopes) < 2:
        return default_hm2, float("nan")
    a = float(np.sqrt(np.mean(np.square(slopes))))
    q2 = a * a * cover_s
    h = q2 / (C_LIGHT ** 2 * 2 * np.pi ** 2)
    return float(min(max(default_hm2, h), 1e-17)), a
