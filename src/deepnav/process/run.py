"""The processing chain: time alignment, SPP, initialisation, measurement preparation,
forward filter, RTS smoother (package doc)."""
from __future__ import annotations

import dataclasses

import numpy as np

from ..io.errors import InputError
from .adapt import adapt_noise
from .config import ProcessConfig
from .constraints import constraint_epochs
from .gnss_input import isb_from_spp, isb_layout, signal_epochs, signal_spp
from .init import initialize
from .loading import FixSolution, GnssData, _require_file, align_epochs, load_gnss, load_imu, load_pos_fixes
from .presets import GRADES, clock_model_from_spp, resolve_presets
from .recovery import record_with_recovery, smooth_segments
from .reference_frame import declare_reference
from .result import ProcessResult
from .stats import compute_stats
from .time_offset import process_time_offset

__all__ = ["process"]


def _sigmas(base, el_term, el):
    s2 = base ** 2 + np.where(np.isfinite(el), (el_term / np.maximum(np.sin(el), 0.05)) ** 2, el_term ** 2 * 4)
    return np.sqrt(s2)



def _significant(x, sigma, n_sigma: float = 3.0, min_abs: float = 0.02) -> bool:
    """An estimated time shift worth applying: beyond ``n_sigma`` and ``min_abs`` s (the
    rule of :mod:`deepnav.process.time_offset`)."""
    return abs(x) > n_sigma * sigma and abs(x) > min_abs


def in_windows(sow, windows) -> np.ndarray:
    """(E,) bool: ``sow`` inside any ``(a, b)`` window (inclusive)."""
    sow = np.asarray(sow, float)
    m = np.zeros(sow.shape, bool)
    for a, b in windows:
        m |= (sow >= a) & (sow <= b)
    return m


def process(cfg: ProcessConfig, log=None, gnss: GnssData | FixSolution | None = None) -> ProcessResult:
    """Run the whole chain (module doc) without writing anything. ``[gnss] format =
    'pos'``: loose coupling on the fixes of an RTKLIB ``.pos`` (no SPP; the fixes take
    its place in the initialisation and the comparisons)."""
    from ..estimation.engine import FilterConfig, NavInit, initial_covariance
    from ..estimation.layout import StateLayout
    from ..estimation.smoother import rts_smooth, run_recording_filter

    pos_in = cfg.gnss.format == "pos"
    load_info = {}
    lay = cfg.imu.layout
    if log is None and not (lay is not None and lay.time_scale in ("gps_week_sow", "gpst_unix", "utc_unix", "tag")):
        log = load_imu(cfg.imu, None, None, load_info)     # no GNSS week needed: read (and check) it first
    if pos_in:
        gnss = load_pos_fixes(cfg.gnss) if gnss is None else gnss
        leap = None
    else:
        gnss = load_gnss(cfg.gnss) if gnss is None else gnss
        leap = getattr(gnss.nav, "leap_seconds", None)
    log = load_imu(cfg.imu, gnss.week0, leap, load_info) if log is None else log
    T = 1.0 / float(log.rate_hz)
    lever = np.asarray(cfg.filter.lever_arm, float)
    if cfg.imu.week and cfg.imu.week != gnss.week0:
        raise InputError(cfg.imu.path, None, "imu.week", f"week {cfg.imu.week} differs from the GNSS week {gnss.week0}")
    # --- time alignment (GPS sow of week0); the IMU-GNSS time offset estimated from the data
    i_all, offset_s, inside, ge, spp, prep = _align(cfg, log, gnss, T, pos_in)
    log, off_info = process_time_offset(cfg, log, gnss, spp, ge, pos_in)
    realign = bool(off_info["time_offset"]["applied_s"])
    lag = off_info["time_offset"].get("pos_velocity_lag_s")
    if pos_in and lag is not None and "gnss.vel_lag" not in cfg.explicit and cfg.gnss.use_vel \
            and _significant(lag, off_info["time_offset"]["pos_velocity_lag_sigma_s"]):
        # the .pos velocities lag their positions (a filtered velocity): not set in the config,
        # so the measured lag is compensated (said on the summary line), the fixes read again
        cfg = dataclasses.replace(cfg, gnss=dataclasses.replace(cfg.gnss, vel_lag=float(lag)))
        gnss = load_pos_fixes(cfg.gnss)
        off_info.pop("warning_pos_velocity_lag", None)
        off_info["time_offset"]["vel_lag_applied_s"] = float(lag)
        realign = True
    if realign:                                                # an estimate applied: align again
        i_all, offset_s, inside, ge, spp, prep = _align(cfg, log, gnss, T, pos_in)
    load_info.update(off_info)
    cfg, load_info["presets"] = resolve_presets(cfg, log, spp)
    if not pos_in and "filter.clk_hm2" not in cfg.explicit and getattr(spp, "clk_drift_m_s", None) is not None:
        # the receiver's oscillator from its own single-point clock drift (process.presets)
        ok = spp.valid
        h, a = clock_model_from_spp(spp.sow[ok], spp.clk_drift_m_s[ok], cfg.filter.clk_hm2)
        load_info["clock_model"] = {"clk_hm2": h, "drift_rate_rms_m_s2": a, "default_clk_hm2": cfg.filter.clk_hm2}
        cfg = dataclasses.replace(cfg, filter=dataclasses.replace(cfg.filter, clk_hm2=h))
    spp_i = i_all[ge]
    # fixes inside outage windows are withheld from the initialisation too
    tags = gnss.sow[ge]                            # the GNSS epochs' own time tags (windows refer to them)
    ini = initialize(cfg, log, T, spp, spp_i, ~in_windows(tags, cfg.outage.all_windows()), lever)
    i0, C_eb0, v0, r0, p0, info = ini.i0, ini.C_eb, ini.v_e, ini.r_imu, ini.p, ini.info
    info.update(load_info)
    qr = getattr(log, "quality", None)
    if qr is not None:
        # what the IMU checks found (gaps, duplicates, spikes, saturation: io.imu_readers),
        # in the summary whatever the policy did with it
        info["imu_quality"] = qr.summary()
        info["imu_issues"] = [str(i) for i in qr.issues]
    info["epochs_dropped_outside_imu"] = int((~inside).sum())
    info["max_abs_time_offset_s"] = float(np.max(np.abs(offset_s[ge])))
    info["rms_time_offset_s"] = float(np.sqrt(np.mean(offset_s[ge] ** 2)))
    # --- engine indices
    k = spp_i - i0 + 1
    use = k >= 1
    eu = np.flatnonzero(use)
    sow0 = float(log.t[i0] - T)
    fl = StateLayout.preset(cfg.filter.layout)
    if getattr(gnss, "code", None) is not None:      # real receiver, several systems: isb_X blocks
        fl = isb_layout(fl, gnss.sats)
        if cfg.gnss.use_tdcp and cfg.filter.coupling == "tight":     # TDCP: the stochastic clone
            from ..estimation.layout import BLOCKS
            fl = StateLayout(tuple(b for b in BLOCKS if b in set(fl.blocks) | {"clone"}))
    ic = cfg.init
    fcfg = FilterConfig(layout=fl, frame="e", closed_loop=True, use_pr=cfg.gnss.use_pr, use_prr=cfg.gnss.use_prr,
                        gate=cfg.filter.gate, huber_k=cfg.filter.huber_k, cov_rate_hz=cfg.filter.cov_rate, pos_sigma=ic.pos_sigma,
                        vel_sigma=ic.vel_sigma, att_sigma=tuple(ic.att_sigma), clk_sigma=tuple(ic.clk_sigma),
                        instrument_rw=cfg.filter.instrument_rw, clk_h0=cfg.filter.clk_h0,
                        clk_hm2=cfg.filter.clk_hm2,
                        nhc_sigma=cfg.filter.nhc_sigma, zupt_sigma=cfg.filter.zupt_sigma,
                        zaru_sigma=cfg.filter.zaru_sigma, tdcp_pairs=cfg.gnss.tdcp_pairs,
                        tdcp_rate_sigma=cfg.gnss.tdcp_rate_sigma)
    spec = cfg.imu.spec(log.rate_hz)
    P0 = initial_covariance(fcfg, spec)
    sg = ini.gyro_sigma
    if sg is not None and "gyro_drift" in fl and ic.static_bias_prior:
        # the static mean measured the gyro bias: its prior sigma replaces the spec's
        i = fl.start("gyro_drift")
        for a in range(3):
            P0[i + a, i + a] = min(P0[i + a, i + a], max(sg[a], 1e-7) ** 2)
    att_ned = ini.att_sigma_ned
    if att_ned is not None:            # heading search: roll, pitch, heading prior sigmas (NED) -> ECEF phi
        from ..earth import dcm_en_ned, ecef_to_geodetic
        C = dcm_en_ned(*ecef_to_geodetic(r0)[:2])
        P0[fl.att, fl.att] = C @ np.diag(np.square(att_ned)) @ C.T
    windows = cfg.outage.all_windows()
    wh = in_windows(tags[eu], windows)          # epochs withheld (recorded without update)
    info["outage_windows"] = len(windows)
    info["epochs_withheld"] = int(wh.sum())
    if pos_in:
        meas, rows = _pos_measurements(spp, k, eu, wh)
        cdt = cddt = 0.0
        isb0 = np.zeros(5)
    else:
        meas, rows, cdt, cddt, isb0 = _raw_measurements(cfg, gnss, spp, prep, k, use, eu, wh, T, sow0, log, r0, C_eb0, v0,
                                                  lever, info)
    init = NavInit(C_eb0, v0, r0, cdt, cddt, p0, isb=isb0)
    dth = log.dtheta_b[i0:]
    dvb = log.dv_b[i0:]
    # each sample integrated over its own interval (the engine's dt keyword; T stays the nominal)
    dts = np.ascontiguousarray(log.intervals[i0:], dtype=float)
    kw = {}
    from ..earth import ecef_to_geodetic as _geo
    lat0, _, h0 = _geo(r0)
    cons, cinfo = constraint_epochs(cfg, log, i0, T, lat0, h0)
    if cons is not None:
        kw["constraints"] = cons
        info.update(cinfo)
    from ..estimation.integrity import integrity_summary, quality_flags
    def forward(spec_, meas_=meas):
        if cfg.filter.recover:
            # divergence monitor on the forward pass; re-start from the next usable fix (instrument
            # estimates kept); the smoother runs per segment (never across a re-start)
            return record_with_recovery(dth, dvb, T, init, fcfg, spec_, meas_, P0,
                                        _restart_fixes(spp, k, eu, wh, rows), lever_b=lever, dt=dts,
                                        constraints=kw.get("constraints"), config=_integrity_config(meas_, T),
                                        clk_sigma=tuple(ic.clk_sigma), holes=_imu_holes(dts))
        rec_ = run_recording_filter(None, dth, dvb, T, init, fcfg, spec_, meas_, P0=P0, lever_b=lever, dt=dts, **kw)
        return rec_, [], np.zeros(0, np.int64)

    rec, ev, reinit = forward(spec)
    if cfg.filter.adapt_noise:
        gp = GRADES.get(cfg.grade)
        bi_max = gp.bi_max_factor if gp is not None else 3.0
        ex = cfg.explicit
        locked = {k for k, keys in (("white", ("imu.arw", "imu.vrw")), ("bi", ("imu.gyro_bi", "imu.accel_bi")),
                                    ("meas", ("gnss.pr_sigma", "gnss.prr_sigma", "gnss.pr_sigma_el",
                                              "gnss.prr_sigma_el"))) if any(x in ex for x in keys)}
        rec, ev, reinit, info["noise_adaptation"] = adapt_noise(forward, spec, meas, rec, ev, reinit, bi_max,
                                                                frozenset(locked), grade=gp)
    sm = smooth_segments(rec, reinit, rts_smooth) if cfg.filter.smoother and rec.meas_idx.size > 1 else None
    if kw:
        # constraint-only epochs joined the record: smoothed over all, reported at the GNSS epochs
        sel = np.isin(rec.meas_idx, meas.idx)
        info["constraint_epochs"] = int((~sel).sum())
        if getattr(rec, "cons_res", None) is not None and cfg.filter.nhc:
            cr = np.asarray(rec.cons_res)[:, 6:8]
            info["nhc_residual_rms_m_s"] = np.sqrt(np.nanmean(cr ** 2, axis=0)).tolist()
        rec = _keep_epochs(rec, sel)
        sm = _keep_epochs(sm, sel) if sm is not None else None
    age = int(1.5 * np.median(np.diff(rec.meas_idx))) if rec.meas_idx.size > 1 else 0   # GNSS: 1.5 intervals
    cons_idx = kw["constraints"].idx if kw else ()
    info["integrity"], qual = integrity_summary(rec.t_meas, rec.meas_idx, rec.innov, rec.innov_var,
                                                rec.accepted, rec.out_idx, cons_idx, reinit,
                                                config=_integrity_config(meas, T), max_age=age)
    # the monitor on the stitched record re-declares a divergence before each re-start; the
    # live events (what the run did) replace it
    info["integrity"]["recover"] = bool(cfg.filter.recover)
    if cfg.filter.recover:
        info["integrity"]["events"] = ev
        info["integrity"]["n_divergence"] = sum(e["kind"] == "divergence" for e in ev)
    info["integrity"]["n_reinit"] = int(len(reinit))
    info["integrity"]["reinit_t_s"] = rec.t_samples[reinit].tolist() if rec.t_samples is not None \
        else (reinit * T).tolist()                                 # actual sample times (as the events' t)
    info["integrity"]["reinit_k"] = reinit.tolist()                # engine sample indices
    qual_sm = None
    if sm is not None:
        from ..estimation.integrity import epoch_stats
        qual_sm = quality_flags(sm.idx, rec.meas_idx, epoch_stats(rec.innov, rec.innov_var, rec.accepted)[1],
                                cons_idx, reinit, max_age=age)
    ref = ref_raw = None
    if cfg.reference:
        from ..io.reference import read_rtklib_pos
        _require_file(cfg.reference, "run.reference")
        ref_raw = read_rtklib_pos(cfg.reference)
        okr = spp.valid & ~in_windows(spp.sow, windows)
        ref, info["reference_declared"] = declare_reference(cfg, ref_raw, None if pos_in else spp.sow[okr],
                                                            None if pos_in else spp.r_e[okr])
    withheld = in_windows(tags[rows], windows)
    res = ProcessResult(config=cfg, T=T, sow0=sow0, week0=gnss.week0, i0=i0, forward=rec, smoothed=sm, spp=spp,
                        spp_k=k, sats=() if pos_in else gnss.sats, init_info=info, stats={}, reference=ref,
                        ep_rows=rows, withheld=withheld, quality=qual, quality_smoothed=qual_sm,
                        reference_raw=ref_raw, ep_tags=np.asarray(tags[rows], float))
    stats = compute_stats(res, use)
    return dataclasses.replace(res, stats=stats)



def _align(cfg, log, gnss, T, pos_in):
    """GNSS epochs -> IMU samples: ``(i_all, offset_s, inside, ge, spp, prep)`` (``offset_s (E,)`` s: each
    GNSS tag minus the end time of its IMU sample; ``inside``
    the epochs in the IMU span, ``ge`` those used; the fixes / SPP moved to the IMU sample
    times)."""
    i_all, offset_s, ok_all = align_epochs(log.t, gnss.sow, T)
    inside = ok_all & (gnss.sow >= log.t[0] - T) & (gnss.sow <= log.t[-1] + T / 2)
    if inside.sum() < 2:
        raise ValueError(f"fewer than 2 GNSS epochs inside the IMU span ({log.t[0]:.3f} .. {log.t[-1]:.3f} s of "
                         f"week {gnss.week0}; GNSS {gnss.sow[0]:.3f} .. {gnss.sow[-1]:.3f})")
    ge = np.flatnonzero(inside)
    if pos_in:
        # two fixes on one IMU sample (IMU gap): keep the first
        ge = ge[np.concatenate([[True], np.diff(i_all[ge]) > 0])]
        # fix moved to the IMU sample time to first order: r(t_i) = r(s) - v dt
        fx = gnss.take(ge)
        dtv = offset_s[ge, None]
        r_sh = fx.r_e - np.where(np.isfinite(fx.v_e), fx.v_e, 0.0) * dtv
        spp = dataclasses.replace(fx, r_e=r_sh, sow=fx.sow - offset_s[ge])
        prep = None
    else:
        spp, prep = _raw_spp(cfg, gnss, ge, offset_s)
    return i_all, offset_s, inside, ge, spp, prep


HOLE_MIN_S = 0.5     # an IMU interval this long (and 5 nominal ones) is a hole of unknown motion


def _imu_holes(dts) -> list:
    """Holes of the IMU log bridged by the reader (``dts`` (N,) s, the engine's sample
    intervals; sample ``j`` is engine sample ``j + 1``): intervals longer than
    ``HOLE_MIN_S`` and 5 median intervals. Returns ``[(k_before, k_after), ...]`` engine
    sample indices (the hole lies between them), for the re-start of
    :func:`deepnav.process.recovery.record_with_recovery`."""
    d = np.asarray(dts, float)
    if d.size < 3:
        return []
    j = np.flatnonzero((d > HOLE_MIN_S) & (d > 5.0 * float(np.median(d))))
    return [(int(i), int(i) + 1) for i in j]


def _integrity_config(meas, T):
    """The monitor's defaults (10-s window, 10-s cool-down), widened to three / two GNSS
    intervals for sparse data (a 30-s RINEX holds no epoch in a 10-s window worth testing)."""
    from ..estimation.integrity import IntegrityConfig
    c = IntegrityConfig()
    if meas.idx.size < 2:
        return c
    dt = float(np.median(np.diff(meas.idx))) * T
    return dataclasses.replace(c, window_s=max(c.window_s, 3.0 * dt), cooldown_s=max(c.cooldown_s, 2.0 * dt))


def _restart_fixes(spp, k, eu, wh, rows):
    """Fixes a re-initialisation may start from: ``(engine index, antenna r (F,3), v (F,3))``
    of the valid single-point (or external) fixes at the measurement epochs, outage
    windows excluded (the fix is withheld there too)."""
    ok_w = ~np.asarray(wh, bool)
    sel = eu[ok_w]
    sel = sel[np.isin(sel, rows)]
    sel = sel[spp.valid[sel] & np.all(np.isfinite(spp.r_e[sel]), 1)]
    return k[sel], spp.r_e[sel], spp.v_e[sel]


def _pos_measurements(fx, k, eu, wh):
    """Loose epochs from external fixes (rows ``eu`` of ``fx``; ``wh`` withheld: sigma 0)."""
    from ..estimation.engine import LooseEpochs
    sig = fx.sigma[eu].copy()
    sig[wh] = 0.0
    keep = fx.valid[eu] | wh
    rows = eu[keep]
    z = np.concatenate([fx.r_e[rows], np.nan_to_num(fx.v_e[rows])], 1)
    return LooseEpochs(k[rows], np.ascontiguousarray(z), np.ascontiguousarray(sig[keep])), rows


def _raw_spp(cfg, gnss, ge, offset_s):
    from ..gnss.spp import SppConfig, solve_spp
    if getattr(gnss, "code", None) is not None:      # u-blox / RINEX 3: the signals' own SPP
        return signal_spp(cfg, gnss, ge, offset_s)
    klob = getattr(gnss.nav, "klobuchar", None)
    spp_cfg = SppConfig(el_mask=cfg.gnss.el_mask, iono=cfg.gnss.iono and klob is not None, tropo=cfg.gnss.tropo,
                        prr_sigma_m_s=cfg.gnss.prr_sigma)
    sow_e = gnss.sow[ge]
    pr_e = gnss.pr[ge] - np.where(np.isfinite(gnss.prr[ge]), gnss.prr[ge], 0.0) * offset_s[ge, None]
    prr_e = gnss.prr[ge]
    tag_e = sow_e - offset_s[ge]
    spp = solve_spp(gnss.week0, tag_e, gnss.sats, pr_e, gnss.nav, spp_cfg, prr=prr_e)
    return spp, (pr_e, prr_e, tag_e, klob)


def _raw_measurements(cfg, gnss, spp, prep, k, use, eu, wh, T, sow0, log, r0, C_eb0, v0, lever, info):
    """Tight epochs (pseudorange + rate) or loose epochs from the SPP fixes; the initial
    clock. Returns ``(meas, rows, cdt, cddt, isb0)``; ``rows`` the SPP row of each epoch,
    ``isb0`` (5,) m the initial inter-system biases (from the SPP's system clocks; zeros for
    the single-system path)."""
    from ..estimation.engine import LooseEpochs
    from ..gnss.preprocess import prepare_tight
    from ..time import GpsTime
    pr_e, prr_e, tag_e, klob = prep
    t0 = GpsTime(gnss.week0, sow0)
    # approximate receiver positions for the atmosphere models (SPP, held over gaps)
    r_apx = spp.r_e[use].copy()
    okr = np.all(np.isfinite(r_apx), 1)
    if not okr.any():
        r_apx[:] = r0
    else:
        idx = np.maximum.accumulate(np.where(okr, np.arange(len(okr)), 0))
        idx[: np.argmax(okr)] = np.argmax(okr)
        r_apx = r_apx[idx]
    # a missing rate (no Doppler) must not drop the pseudorange: fill it, and give it a zero
    # sigma below (the kernel skips rows whose sigma is 0)
    no_rate = ~np.isfinite(prr_e[use])
    isb0 = np.zeros(5)
    if getattr(gnss, "code", None) is not None:      # signal-aware corrections and weights (gnss_input)
        ep, prs, prrs, el = signal_epochs(cfg, gnss, prep, use, k[use], t0, T, r_apx, info, tag_e[use] - sow0)
        isb0 = isb_from_spp(spp, np.flatnonzero(use))
        okm = ep.ok & ~(np.isfinite(el) & (el < cfg.gnss.el_mask))
    else:
        ep = prepare_tight(gnss.week0, tag_e[use], k[use], gnss.sats, pr_e[use], np.where(no_rate, 0.0, prr_e[use]),
                           gnss.nav, t0, None, "e",
                           T, cfg.gnss.pr_sigma, cfg.gnss.prr_sigma, approx_r_e=r_apx,
                           iono=cfg.gnss.iono and klob is not None, tropo=cfg.gnss.tropo,
                           t_epoch=tag_e[use] - sow0)   # actual sample time (irregular log), not k T
        el = spp.el[use]
        okm = ep.ok & ~(np.isfinite(el) & (el < cfg.gnss.el_mask))
        prs = _sigmas(cfg.gnss.pr_sigma, cfg.gnss.pr_sigma_el, el)
        prrs = np.where(no_rate, 0.0, _sigmas(cfg.gnss.prr_sigma, cfg.gnss.prr_sigma_el, el))
    info["rates_missing"] = int((no_rate & ep.ok).sum())
    reduced = ()
    if cfg.gnss.reduce_to > 0:
        tk = (k[use]) * T + (sow0 - log.t[0] + T)     # s since the IMU start
        m = tk >= cfg.gnss.reduce_from
        if m.any():
            f = int(np.argmax(m))
            cand = np.flatnonzero(okm[f])
            order = cand[np.argsort(-np.nan_to_num(el[f, cand], nan=-1.0))]
            keep = order[: cfg.gnss.reduce_to]
            drop = np.ones(okm.shape[1], bool)
            drop[keep] = False
            okm[np.ix_(m, drop)] = False
            reduced = tuple(gnss.sats[j] for j in keep)
    info["reduced_to"] = list(reduced)
    ep = dataclasses.replace(ep, ok=okm, pr_sigma=prs, prr_sigma=prrs)
    # --- clock from the first epoch with satellites
    cdt = cddt = 0.0
    for e in range(ep.idx.size):
        o = ep.ok[e] & (ep.system_index()[e] == np.min(ep.system_index()[e][ep.ok[e]], initial=9))  # reference clock
        if o.sum() >= 1:
            ra = r0 + C_eb0 @ lever
            rho = np.linalg.norm(ep.sat_pos[e, o] - ra, axis=1)
            u = (ep.sat_pos[e, o] - ra) / rho[:, None]
            cdt = float(np.median(ep.pr[e, o] - rho))
            orr = ep.prr_sigma[e, o] > 0
            if orr.any():
                cddt = float(np.median((ep.prr[e, o] - np.einsum("ij,ij->i", ep.sat_vel[e, o] - v0, u))[orr]))
            else:
                # no Doppler: the clock drift from consecutive single-point clock biases
                sc = spp.clk_m[use]
                okc = np.flatnonzero(np.isfinite(sc))
                if okc.size >= 2:
                    a, b = okc[0], okc[1]
                    cddt = float((sc[b] - sc[a]) / ((k[use][b] - k[use][a]) * T))
            cdt -= cddt * ep.idx[e] * T        # back to the filter start (processing time 0)
            break
    okm_w = ep.ok.copy()
    okm_w[wh] = False                                  # outage windows: no update
    if cfg.filter.coupling == "tight":
        return dataclasses.replace(ep, ok=okm_w), eu, cdt, cddt, isb0
    # loose from the SPP fixes: position always (when valid), velocity only with Doppler
    sv = spp.valid[use] & np.all(np.isfinite(spp.r_e[use]), 1)
    hv = np.all(np.isfinite(spp.v_e[use]), 1)
    cx = spp.cov_x[use]
    cv = spp.cov_v[use]
    scale_p = (cfg.gnss.pr_sigma / 0.5) ** 2          # SPP weights assume ~0.5 m UERE
    ps = np.sqrt(np.maximum(np.trace(cx[:, :3, :3], axis1=1, axis2=2) / 3 * scale_p, 1e-4))
    vs = np.sqrt(np.maximum(np.nan_to_num(np.trace(cv[:, :3, :3], axis1=1, axis2=2) / 3), 1e-6))
    z = np.nan_to_num(np.concatenate([spp.r_e[use], spp.v_e[use]], 1))
    sig = np.concatenate([np.repeat(ps[:, None], 3, 1), np.repeat(np.where(hv, vs, 0.0)[:, None], 3, 1)], 1)
    sig[wh] = 0.0
    keep = sv | wh
    if not keep.any():
        raise ValueError("loose coupling: no single-point fix to use")
    return (LooseEpochs(ep.idx[keep], np.ascontiguousarray(z[keep]), np.ascontiguousarray(np.nan_to_num(sig[keep]))),
            eu[keep], cdt, cddt, isb0)


def _keep_epochs(obj, sel):
    """The same record / smoothed result restricted to the epochs ``sel`` (K,) bool: every
    per-epoch array (first axis K) is sliced; the output-rate arrays are kept."""
    K = sel.size
    out_rate = {"t", "C_nb", "v", "r", "clk", "params", "sigma", "out_idx", "t_samples", "x"}
    smoothed = not hasattr(obj, "meas_idx")
    ch = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == K and (smoothed or f.name not in out_rate):
            ch[f.name] = v[sel]
    return dataclasses.replace(obj, **ch)
