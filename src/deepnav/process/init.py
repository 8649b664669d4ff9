"""Initialisation of the filter state from the IMU log and the single-point fixes
(static levelling + GNSS/gyrocompass heading, or a moving start); see the package doc."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..constants import DEG, OMEGA_E
from ..ins.static_detect import mean_rate_sigma
from .config import ProcessConfig
from .geometry import _course

__all__ = ["InitResult", "initialize"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class InitResult:
    """What the initialisation hands to the filter set-up (:func:`initialize`): the first
    IMU sample used ``i0`` (0-based), attitude ``C_eb`` (body FRD -> ECEF), velocity
    ``v_e`` (m/s) and IMU position ``r_imu`` (ECEF, m), the 27 instrument parameters ``p``
    (the gyro bias of a static start), the prior sigmas the data justify — ``gyro_sigma``
    (3,) rad/s of the static-mean gyro bias, ``att_sigma_ned`` roll, pitch, heading rad of
    a heading search (None: the config's) — and ``info``, what the summary reports."""

    i0: int
    C_eb: np.ndarray
    v_e: np.ndarray
    r_imu: np.ndarray
    p: np.ndarray
    info: dict
    gyro_sigma: np.ndarray | None = None
    att_sigma_ned: tuple | None = None


def _static_rate(cfg: ProcessConfig, log, i_end, lat, h, ca):
    """Mean rate (3,) rad/s over the *static* spans of samples ``0:i_end``
    (:func:`deepnav.ins.static_detect.detect_static`, 1-s windows, per-sample sigmas the
    larger of the declared densities and the window's vibration floor — the declared ones
    alone for a pedestrian), their total time
    (s) and the spans (K,2); the whole window when none (then the spans are ``[[0, i_end]]``)."""
    from ..earth import normal_gravity
    from ..ins.static_detect import StaticDetectorConfig, detect_static, noise_floor, span_means
    im = cfg.imu
    r = math.sqrt(float(log.rate_hz))
    # per-sample sigmas: the declared densities, or the platform's vibration floor (lower
    # quartile of the 1-s window deviations of the static window) when that is larger; a
    # pedestrian has no engine: its floor would be the hand's tremor, and a span is static
    # only if the statistics say so at the grade's own noise
    fa, fg = noise_floor(log.dtheta_b[:i_end], log.dv_b[:i_end], log.intervals[:i_end], quantile=0.25)
    if getattr(cfg, "platform", "") == "pedestrian":
        fa, fg = np.zeros(3), np.zeros(3)
    dcfg = StaticDetectorConfig(accel_sigma=np.maximum(im.vrw * r, fa), gyro_sigma=np.maximum(im.arw * r, fg),
                                g=float(normal_gravity(lat, h)), g_tol=3 * im.accel_bias + 0.05,
                                rate_tol=3 * im.gyro_bias + OMEGA_E)
    det = detect_static(log.dtheta_b[:i_end], log.dv_b[:i_end], log.intervals[:i_end], dcfg)
    spans = det.static_spans if len(det.static_spans) else np.array([[0, i_end]])
    w_s, _, t_s = span_means(log.dtheta_b, log.dv_b, log.intervals, spans) if len(det.static_spans) else \
        (ca.w_b, None, float(np.sum(log.intervals[:i_end])))
    return w_s, t_s, spans, mean_rate_sigma(log.dtheta_b, log.intervals, spans)


def _hypotheses(res, top: int = 5) -> list:
    """The heading search's surviving hypotheses at the hand-over, heaviest first:
    ``[[heading deg, weight], ...]`` (at most ``top``; the summary shows them)."""
    h = res.history
    if "hyp_yaw" not in h:
        return []
    order = np.argsort(-h["hyp_w"])[:top]
    return [[round(float(h["hyp_yaw"][i] / DEG), 2), round(float(h["hyp_w"][i]), 4)] for i in order]


def _search_moving(cfg: ProcessConfig, log, T, spp, spp_i, usable, e0, lever, ex):
    """``init.mode = 'moving'`` with ``heading = 'search'``: the search starts at the first
    epoch faster than ``min_speed`` (level attitude from the accelerometers over the next
    second, which errs by the acceleration / g: covered by the level-frame error state)
    with the gyro bias unknown (its vertical part a search state, sigma ``imu.gyro_bias``);
    the filter starts right after the hand-over epoch with the hand-over attitude and the
    fix there (position, velocity). Returns (i0, C_eb, v_e, r_imu, p (27,), info)."""
    from ..earth import dcm_en_ned, ecef_to_geodetic
    from ..ins.heading_align import HeadingSearchConfig, search_heading
    im = cfg.imu
    i_s = int(spp_i[e0])
    eps = np.flatnonzero(usable & (spp_i >= i_s))
    if eps.size < 3:
        raise ValueError("init.heading = 'search': fewer than 3 GNSS velocities after the moving start")
    n1 = max(2, int(round(log.rate_hz)))
    f = log.dv_b[i_s:i_s + n1].sum(0) / log.intervals[i_s:i_s + n1].sum()
    roll, pitch = math.atan2(-f[1], -f[2]), math.atan2(f[0], math.hypot(f[1], f[2]))
    lat, lon, _ = ecef_to_geodetic(spp.r_e[e0])
    C_en = dcm_en_ned(lat, lon)
    v_ne = (spp.v_e[eps] @ C_en)[:, :2]
    sv = np.asarray(spp.sigma)[eps, 3:5] if getattr(spp, "sigma", None) is not None else np.zeros((eps.size, 2))
    v_sig = np.where(np.all(sv > 0, axis=1), np.sqrt(np.mean(sv ** 2, axis=1)), 0.1)
    hcfg = HeadingSearchConfig(gyro_bias_sigma=im.gyro_bias, accel_sigma=im.accel_bias,
                               level_sigma=max(im.accel_bias, 0.5), arw=im.arw, vrw=im.vrw,
                               gyro_sf_sigma=im.gyro_sf, gyro_mis_sigma=im.gyro_mis)
    stop = int(spp_i[eps[-1]]) + 1
    res = search_heading(log.dtheta_b[i_s:stop], log.dv_b[i_s:stop], log.intervals[i_s:stop], spp_i[eps] - i_s, v_ne,
                         roll0=roll, pitch0=pitch, v_sigma=v_sig, config=hcfg)
    if not res.converged:
        raise ValueError("init.heading = 'search': the heading search did not converge "
                         f"(mixture sigma {res.sigma_yaw / DEG:.1f} deg at the last epoch)")
    eh = int(eps[res.k_handover])
    i0 = int(spp_i[eh]) + 1                  # the hand-over state is at the end of sample spp_i[eh]
    C_en_h = dcm_en_ned(*ecef_to_geodetic(spp.r_e[eh])[:2])
    C_eb = C_en_h @ res.C_nb
    p = np.zeros(27)
    p[15:18] = res.C_nb.T @ np.array([0.0, 0.0, res.x[3]])   # vertical gyro bias of the search
    info = {"mode": "moving", "heading_source": f"search (Gaussian sum, {hcfg.n_hyp} hypotheses, GNSS velocity)",
            "heading_deg": float(res.yaw / DEG), "sigma_heading_deg": float(res.sigma_yaw / DEG),
            "search_hypotheses": _hypotheses(res),
            "search_start_s": float(i_s * T), "search_handover_s": float(res.i_handover * T + i_s * T),
            "search_epochs": int(res.k_handover + 1), "start_sow": float(log.t[i0])}
    ex.att_sigma_ned = (cfg.init.att_sigma[0], cfg.init.att_sigma[1], float(res.sigma_yaw))
    return i0, C_eb, spp.v_e[eh].copy(), spp.r_e[eh] - C_eb @ lever, p, info


def _search_heading(cfg: ProcessConfig, log, T, spp, spp_i, usable, i_end, lat, lon, h, roll, pitch, ca, ex):
    """``init.heading = 'search'`` on a static start: the heading is unknown (any value).

    Gyro bias from the *static* spans of the window (:func:`deepnav.ins.static_detect.detect_static`
    with the IMU's declared noise; the whole window if none) minus the Earth rate (its
    horizontal part needs the heading: iterated twice with the search result); then the
    Gaussian-sum search (:func:`deepnav.ins.heading_align.search_heading`) from the last
    static epoch over the GNSS velocities (NED) of the usable epochs, with the bias removed
    from the gyro increments. Returns (yaw at the start (rad), gyro bias (3,), info); the
    filter's heading prior sigma becomes the search's mixture sigma at hand-over
    (``ex.att_sigma_ned``, applied in NED by the run; ``ex.static_mean_sigma`` the static
    mean's own sigma, :class:`_Extras`)."""
    from ..attitude import dcm_nb_from_euler
    from ..earth import dcm_en_ned
    from ..ins.heading_align import HeadingSearchConfig, search_heading
    im = cfg.imu
    w_s, t_s, spans, s_w = _static_rate(cfg, log, i_end, lat, h, ca)
    w_ie_n = OMEGA_E * np.array([math.cos(lat), 0.0, -math.sin(lat)])
    eps = np.flatnonzero(usable & (spp_i >= i_end - 1))
    if eps.size < 3:
        raise ValueError("init.heading = 'search': fewer than 3 GNSS velocities after the static start")
    C_ne = dcm_en_ned(lat, lon).T
    v_ne = (spp.v_e[eps] @ C_ne.T)[:, :2]
    sv = np.asarray(spp.sigma)[eps, 3:5] if getattr(spp, "sigma", None) is not None else np.zeros((eps.size, 2))
    v_sig = np.where(np.all(sv > 0, axis=1), np.sqrt(np.mean(sv ** 2, axis=1)), 0.1)
    # the bias the search starts from errs by the static mean's own sigma (wander included)
    s_g = math.sqrt(im.arw ** 2 / max(t_s, T) + (OMEGA_E * math.cos(lat)) ** 2 + float(np.max(s_w)) ** 2)
    s_g = min(s_g, im.gyro_bias) if im.gyro_bias > 0 else s_g
    hcfg = HeadingSearchConfig(gyro_bias_sigma=s_g, accel_sigma=im.accel_bias, level_sigma=im.accel_bias,
                               arw=im.arw, vrw=im.vrw, gyro_sf_sigma=im.gyro_sf, gyro_mis_sigma=im.gyro_mis)
    yaw = 0.0
    stop = int(spp_i[eps[-1]]) + 1
    for _it in range(2):
        bg = w_s - dcm_nb_from_euler(roll, pitch, yaw).T @ w_ie_n
        dth = log.dtheta_b[:stop] - bg * log.intervals[:stop, None]
        res = search_heading(dth, log.dv_b[:stop], log.intervals[:stop], spp_i[eps], v_ne, roll0=roll, pitch0=pitch,
                             v_sigma=v_sig, config=hcfg)
        if not res.converged:
            raise ValueError("init.heading = 'search': the heading search did not converge "
                             f"(mixture sigma {res.sigma_yaw / DEG:.1f} deg at the last epoch; a straight "
                             "line at constant speed does not show the heading)")
        yaw = res.yaw0
    info = {"heading_source": f"search (Gaussian sum, {hcfg.n_hyp} hypotheses, GNSS velocity)",
            "heading_deg": float(yaw / DEG), "sigma_heading_deg": float(res.sigma_yaw / DEG),
            "search_hypotheses": _hypotheses(res),
            "search_handover_s": float(res.i_handover * T), "search_epochs": int(res.k_handover + 1),
            "static_spans_s": (spans * T).tolist(), "static_span_total_s": float(t_s)}
    ex.static_mean_sigma = s_w
    ex.att_sigma_ned = (cfg.init.att_sigma[0], cfg.init.att_sigma[1], float(res.sigma_yaw))
    return yaw, bg, info


@dataclasses.dataclass
class _Extras:
    """The typed values of :class:`InitResult` the helpers of :func:`_initialize` find on the
    way (``None``: not found): the gyro-bias prior sigma (3,) rad/s, the attitude prior
    sigma (roll, pitch, yaw) rad in NED, the static mean rate's own sigma (3,) rad/s."""

    gyro_sigma: np.ndarray | None = None
    att_sigma_ned: tuple | None = None
    static_mean_sigma: np.ndarray | None = None


def initialize(cfg: ProcessConfig, log, T, spp, spp_i, spp_ok, lever) -> InitResult:
    """The initial state (module doc) as an :class:`InitResult`."""
    ex = _Extras()
    i0, C_eb, v_e, r_imu, p, info = _initialize(cfg, log, T, spp, spp_i, spp_ok, lever, ex)
    return InitResult(i0=i0, C_eb=C_eb, v_e=v_e, r_imu=r_imu, p=p, gyro_sigma=ex.gyro_sigma,
                      att_sigma_ned=ex.att_sigma_ned, info=info)


def _initialize(cfg: ProcessConfig, log, T, spp, spp_i, spp_ok, lever, ex):
    """Returns (i0, C_nb_e, v_e, r_e, p (27,), info); the values for :class:`InitResult`'s
    typed fields go into ``ex`` (:class:`_Extras`), ``info`` holds the report only."""
    from ..attitude import dcm_nb_from_euler, euler_from_dcm_nb
    from ..earth import dcm_en_ned, ecef_to_geodetic
    from ..ins.alignment import FineAlignmentConfig, coarse_align_log, fine_align, strapdown_ned
    ic = cfg.init
    valid = spp.valid & spp_ok & np.all(np.isfinite(spp.r_e), 1)
    if not valid.any():
        raise ValueError("no single-point GNSS fix inside the IMU span: cannot initialize")
    has_v = valid & np.all(np.isfinite(spp.v_e), 1)
    course, speed = _course(np.where(has_v[:, None], spp.v_e, 0.0), np.where(valid[:, None], spp.r_e, 1e7))
    speed = np.where(has_v, speed, np.nan)
    ev = np.flatnonzero(valid)
    fast = ev[speed[ev] > ic.min_speed]
    speed_fallback = None
    if fast.size == 0 and ic.heading != "gyrocompass":
        # a walker never reaches the car-like default: take a walking pace (0.7 m/s, several
        # times a Doppler velocity sigma) rather than refuse; said in the summary
        slow_fast = ev[speed[ev] > 0.7]
        if slow_fast.size >= 3:
            fast, speed_fallback = slow_fast, 0.7
    if not has_v.any() and ic.mode != "static":
        raise ValueError("no GNSS velocity (Doppler) to detect a static start or to give a heading: "
                         "set init.mode = 'static' and init.heading = 'gyrocompass'")

    def need_course():
        if fast.size == 0:
            raise ValueError(f"the vehicle never exceeds init.min_speed = {ic.min_speed} m/s: no GNSS heading "
                             f"(a static data set needs init.heading = 'gyrocompass')")
    info = {}
    if speed_fallback is not None:
        info["min_speed_fallback_m_s"] = speed_fallback
        msg = (f"no GNSS speed above init.min_speed = {ic.min_speed} m/s; the course epochs above "
               f"{speed_fallback} m/s are used instead")
        if "init.min_speed" in getattr(cfg, "explicit", ()):
            # the user's own setting overridden: loud (exit 3), never a quiet remark
            info["loud_min_speed"] = msg + " (the configured value was overridden: set it below the data's speeds)"
        else:
            info["warning_min_speed"] = msg
    # static window: valid epochs from the first, slower than static_speed
    e_first = ev[0]
    slow = ev[(ev >= e_first)]
    n_static = 0
    for e in slow:
        if speed[e] < ic.static_speed or (np.isnan(speed[e]) and ic.mode == "static"):
            n_static += 1
        else:
            break
    static_epochs = slow[:n_static]
    t_static = (spp_i[static_epochs[-1]] - spp_i[static_epochs[0]]) * T if n_static > 1 else 0.0
    mode = ic.mode
    if mode == "auto":
        mode = "static" if (t_static >= ic.min_static and spp_i[static_epochs[0]] * T < 5.0) else "moving"
    info["mode"] = mode
    p = np.zeros(27)
    if mode == "static":
        if n_static < 2:
            raise ValueError("init.mode = 'static' but the vehicle is not static at the first GNSS epochs")
        i_end = int(spp_i[static_epochs[-1]]) + 1
        r_ant = np.mean(spp.r_e[static_epochs], axis=0)
        lat, lon, h = ecef_to_geodetic(r_ant)
        ca = coarse_align_log(log, 0, i_end)
        w_ie_n = OMEGA_E * np.array([np.cos(lat), 0.0, -np.sin(lat)])
        C_nb = ca.C_nb
        info.update(static_s=float(i_end * T), roll_deg=float(ca.roll / DEG), pitch_deg=float(ca.pitch / DEG),
                    gyrocompass_lat_deg=float(ca.lat / DEG), site_lat_deg=float(lat / DEG))
        if ic.heading == "gyrocompass":
            fa = fine_align(log, lat, lon, h, C_nb0=C_nb, stop=i_end, config=FineAlignmentConfig(
                sigma_bg0=cfg.imu.gyro_bias, sigma_ba0=cfg.imu.accel_bias, arw=cfg.imu.arw, vrw=cfg.imu.vrw,
                sigma_v=0.05))
            C_nb = fa.C_nb
            p[15:18] = fa.gyro_bias
            p[0:3] = fa.accel_bias
            info.update(heading_source="gyrocompass+fine", heading_deg=float(fa.yaw / DEG),
                        sigma_heading_deg=float(fa.sigma_yaw / DEG))
        elif ic.heading == "search":
            roll, pitch, _ = euler_from_dcm_nb(C_nb)
            yaw, bg, sinfo = _search_heading(cfg, log, T, spp, spp_i, valid & has_v, i_end, lat, lon, h,
                                             roll, pitch, ca, ex)
            C_nb = dcm_nb_from_euler(roll, pitch, yaw)
            p[15:18] = bg
            info.update(sinfo)
        else:
            need_course()
            roll, pitch, _ = euler_from_dcm_nb(C_nb)
            yaw = 0.0
            first = fast[: ic.n_course]
            w_b = ca.w_b
            if ic.static_spans:             # gyro bias only from genuinely static spans
                w_b, t_span, spans, s_w = _static_rate(cfg, log, i_end, lat, h, ca)
                info.update(static_spans_s=(spans * T).tolist(), static_span_total_s=float(t_span))
                ex.static_mean_sigma = s_w
            for _it in range(2):
                C0 = dcm_nb_from_euler(roll, pitch, yaw)
                # gyro bias = static mean rate - Earth rate in body axes (heading-dependent part
                # iterated with the heading)
                bg = w_b - C0.T @ w_ie_n
                offs = []
                C = C0
                prev = None
                i_prev = 0
                for e in first:
                    i_e = int(spp_i[e]) + 1
                    C, _, _, prev, _ = strapdown_ned(C, np.zeros(3), lat, lon, h, log.dtheta_b[i_prev:i_e],
                                                     log.dv_b[i_prev:i_e], log.intervals[i_prev:i_e], gyro_bias=bg,
                                                     move_position=False, prev=prev)
                    i_prev = i_e
                    offs.append(course[e] - euler_from_dcm_nb(C)[2])
                d = float(np.angle(np.mean(np.exp(1j * np.asarray(offs)))))
                yaw = yaw + d
            C_nb = dcm_nb_from_euler(roll, pitch, yaw)
            p[15:18] = bg
            info.update(heading_source="gnss course back-propagated", heading_deg=float(yaw / DEG),
                        course_epochs=int(len(first)),
                        course_spread_deg=float(np.std(np.angle(np.exp(1j * (np.asarray(offs) - d)))) / DEG))
        info["gyro_bias_init_rad_s"] = p[15:18].tolist()
        # sigma of the static-mean gyro bias: white noise over the window, plus the Earth
        # rate projected through the heading uncertainty (horizontal axes)
        t_s = max(float(info.get("static_span_total_s", i_end * T)), T)
        s_psi = info["sigma_heading_deg"] * DEG if ic.heading == "search" else ic.att_sigma[2]
        s_h = OMEGA_E * math.cos(lat) * s_psi
        # plus the spread of the data themselves (a hand-held "static" span turns slowly:
        # ins.static_detect.mean_rate_sigma), never below the white-noise figure
        s_w = ex.static_mean_sigma
        if s_w is None:
            s_w = mean_rate_sigma(log.dtheta_b, log.intervals, np.array([[0, i_end]]))
        sg = np.sqrt(cfg.imu.arw ** 2 / t_s + np.array([s_h, s_h, 0.0]) ** 2 + np.asarray(s_w) ** 2)
        info["gyro_bias_static_sigma_rad_s"] = sg.tolist()
        ex.gyro_sigma = sg
        i0 = 0
        C_en = dcm_en_ned(lat, lon)
        C_eb = C_en @ C_nb
        r_imu = r_ant - C_eb @ lever
        v_e = np.zeros(3)
    elif ic.heading == "search":
        need_course()
        i0, C_eb, v_e, r_imu, p, sinfo = _search_moving(cfg, log, T, spp, spp_i, valid & has_v, fast[0], lever,
                                                        ex)
        info.update(sinfo)
    else:
        need_course()
        e0 = fast[0]
        i_e = int(spp_i[e0])
        i0 = max(0, i_e - 1)       # engine index of the epoch becomes 1 + (i_e - i0) = 2
        lat, lon, h = ecef_to_geodetic(spp.r_e[e0])
        C_nb = dcm_nb_from_euler(0.0, 0.0, course[e0])
        C_eb = dcm_en_ned(lat, lon) @ C_nb
        r_imu = spp.r_e[e0] - C_eb @ lever
        v_e = spp.v_e[e0]
        info.update(heading_source="gnss course", heading_deg=float(course[e0] / DEG),
                    start_sow=float(log.t[i0]))
    return i0, C_eb, v_e, r_imu, p, info

