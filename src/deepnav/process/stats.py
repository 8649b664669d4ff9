"""Statistics of a processing run: innovations, SPP agreement, continuity, instrument
errors, reference comparison; the summary text and the per-epoch SPP comparison table."""
from __future__ import annotations

import math

import numpy as np

from ..constants import DEG_PER_H, MG
from .adapt import adaptation_lines
from .geometry import _enu_of
from .outage import outage_stats
from .presets import presets_line
from .reference_frame import reference_line
from .result import ProcessResult
from .time_offset import summary_line

__all__ = ["compute_stats", "summary_text", "spp_comparison_table"]


def _ant(res, C, r):
    lever = np.asarray(res.config.filter.lever_arm, float)
    return r + np.einsum("kij,j->ki", C, lever)


def _rows(res, use):
    """SPP (or fix) row of each forward epoch (``res.ep_rows``; old results: the used rows)."""
    return np.asarray(res.ep_rows) if res.ep_rows is not None else np.flatnonzero(use)


def _expected_sigmas(res, rows):
    """(horizontal per axis, vertical) expected sigma of the fixes: ``HDOP pr_sigma /
    sqrt 2``, ``VDOP pr_sigma`` for SPP; the file's (scaled) sigmas for external fixes."""
    spp = res.spp
    if hasattr(spp, "sig_h"):
        return spp.sig_h[rows], spp.sig_u[rows]
    if "signals" in getattr(spp, "meta", {}) and spp.cov_x is not None:
        # real receiver (process.gnss_input): the SPP's own covariance from its actual weights
        # (C/N0, receiver sigmas, model terms), ENU; pr_sigma x DOP is not its scatter there
        c = _enu_of(spp.r_e[rows])
        cv = np.einsum("kji,kjl,klm->kim", c, spp.cov_x[rows][:, :3, :3], c)
        return np.sqrt((cv[:, 0, 0] + cv[:, 1, 1]) / 2), np.sqrt(cv[:, 2, 2])
    u = res.config.gnss.pr_sigma
    return spp.hdop[rows] * u / math.sqrt(2), spp.vdop[rows] * u


def compute_stats(res: ProcessResult, use) -> dict:
    """Numbers for the report (all SI unless the key says otherwise)."""
    rec = res.forward
    L = rec.layout
    st = {"name": res.config.name, "init": res.init_info, "epochs": int(rec.meas_idx.size),
          "duration_s": float(rec.t[-1])}
    # innovations (accepted), per kind
    loose = res.config.filter.coupling == "loose"
    st["innovation_kinds"] = ["pos", "vel"] if loose else ["pr", "prr"]
    for kind, name in ((0, "pr"), (1, "prr")):
        # loose coupling: kind 0 = position components (x, y, z), kind 1 = velocity
        r = rec.innov[..., kind]
        v = rec.innov_var[..., kind]
        a = rec.accepted[..., kind] & np.isfinite(r)
        tot = np.isfinite(r).sum()
        z = r[a] / np.sqrt(v[a])
        st[f"innov_{name}"] = {"n": int(a.sum()), "rejected": int(tot - a.sum()),
                               "mean": float(np.mean(z)) if z.size else float("nan"),
                               "std": float(np.std(z)) if z.size else float("nan"),
                               "rms_m": float(np.sqrt(np.mean(r[a] ** 2))) if z.size else float("nan")}
    if rec.innov.shape[-1] == 3:        # TDCP rows (kind 2): used, rejected by the gate or the slip screen
        r = rec.innov[..., 2]
        v = rec.innov_var[..., 2]
        a = rec.accepted[..., 2] & np.isfinite(r)
        z = r[a] / np.sqrt(v[a])
        st["innov_tdcp"] = {"n": int(a.sum()), "rejected": int(np.isfinite(r).sum() - a.sum()),
                            "mean": float(np.mean(z)) if z.size else float("nan"),
                            "std": float(np.std(z)) if z.size else float("nan"),
                            "rms_m": float(np.sqrt(np.mean(r[a] ** 2))) if z.size else float("nan")}
    st["nis_mean_per_dof"] = float(np.sum(rec.nis) / max(1, np.sum(rec.nmeas)))
    st["epochs_with_update"] = int(np.sum(rec.nmeas > 0))
    st["scalars_per_epoch_min"] = int(np.min(rec.nmeas)) if rec.nmeas.size else 0
    # SPP agreement (antenna positions) at the epochs; posterior and prior
    spp = res.spp
    eu = _rows(res, use)                # SPP row of each forward epoch
    ok = spp.valid[eu] & np.all(np.isfinite(spp.r_e[eu]), 1)
    if res.withheld is not None:
        ok &= ~res.withheld             # outage windows: the fix was not used
    j = np.arange(eu.size)[ok]          # epoch rows of the forward record
    if j.size:
        r_post = _ant(res, rec.ep_C[j], rec.ep_r[j])
        r_prior = _ant(res, rec.ep_C[j], rec.ep_r[j] + rec.dx[j][:, L.pos])
        C = _enu_of(spp.r_e[eu][ok])
        exp_h, exp_u = _expected_sigmas(res, eu[ok])
        for tag, rr in (("post", r_post), ("prior", r_prior)):
            d = np.einsum("kji,kj->ki", C, spp.r_e[eu][ok] - rr)
            zE, zN, zU = d[:, 0] / exp_h, d[:, 1] / exp_h, d[:, 2] / exp_u
            st[f"spp_minus_filter_{tag}"] = {
                "n": int(j.size), "mean_enu_m": d.mean(0).tolist(), "std_enu_m": d.std(0).tolist(),
                "rms_h_m": float(np.sqrt(np.mean(d[:, 0] ** 2 + d[:, 1] ** 2))),
                "rms_u_m": float(np.sqrt(np.mean(d[:, 2] ** 2))),
                "max_h_m": float(np.max(np.hypot(d[:, 0], d[:, 1]))),
                "expected_sigma_h_m_median": float(np.median(exp_h)),
                "expected_sigma_u_m_median": float(np.median(exp_u)),
                "z_std_enu": [float(np.std(zE)), float(np.std(zN)), float(np.std(zU))],
                "frac_within_3sigma": float(np.mean((np.abs(zE) < 3) & (np.abs(zN) < 3) & (np.abs(zU) < 3)))}
        st["spp_pdop_median"] = float(np.median(spp.pdop[eu][ok])) if np.isfinite(spp.pdop[eu][ok]).any() \
            else float("nan")
        st["spp_nsat_median"] = float(np.median(spp.n_used[eu][ok]))
    # continuity: corrections at the resets against their predicted sigma
    dP = np.diagonal(rec.Pm - rec.Pp, axis1=1, axis2=2)
    upd = rec.nmeas > 0
    zc = np.abs(rec.dx) / np.sqrt(np.maximum(dP, 1e-30))
    jumps = np.linalg.norm(rec.dx[:, L.pos], axis=1)
    dvj = np.linalg.norm(rec.dx[:, L.vel], axis=1)
    st["continuity"] = {
        "max_pos_correction_m": float(jumps[upd].max()) if upd.any() else 0.0,
        "median_pos_correction_m": float(np.median(jumps[upd])) if upd.any() else 0.0,
        "max_vel_correction_m_s": float(dvj[upd].max()) if upd.any() else 0.0,
        "max_normalized_pos_correction": float(zc[upd][:, L.pos].max()) if upd.any() else 0.0,
        "max_normalized_vel_correction": float(zc[upd][:, L.vel].max()) if upd.any() else 0.0,
        # a velocity jump dv at a 1 Hz epoch is an apparent acceleration dv / 1 s
        "max_vel_step_between_outputs_m_s": float(np.max(np.linalg.norm(np.diff(rec.v, axis=0), axis=1))),
        "output_interval_s": float(rec.t[1] - rec.t[0]) if rec.t.size > 1 else 0.0,
    }
    # instrument errors: final estimate +- sigma, initial sigma, wander over the last 30 s
    P0 = rec.Pm[0] if rec.Pm.shape[0] else None
    inst = {}
    for blk, unit, scale in (("gyro_drift", "deg/h", 1 / DEG_PER_H), ("accel_bias", "mg", 1 / MG)):
        if blk not in L:
            continue
        sl = L.slices[blk]
        names = L.labels[sl]
        for ii, nm in zip(range(sl.start, sl.stop), names):
            pi = list(L.param_index).index(ii)
            est = rec.ep_params[:, pi]
            sig = rec.ep_sigma[:, ii]
            tt = rec.t_meas
            last = tt >= tt[-1] - 30.0
            e = {"unit": unit, "final": float(est[-1] * scale), "sigma_final": float(sig[-1] * scale),
                 "sigma_initial": float(np.sqrt(P0[ii, ii]) * scale) if P0 is not None else float("nan"),
                 "change_last_30s": float((est[-1] - est[last][0]) * scale),
                 "std_last_30s": float(np.std(est[last]) * scale)}
            if res.smoothed is not None:
                e["smoothed_start"] = float(res.smoothed.params[0, pi] * scale)
                e["smoothed_sigma_start"] = float(res.smoothed.sigma[0, ii] * scale)
            inst[nm] = e
    st["instrument"] = inst
    if res.smoothed is not None:
        sm = res.smoothed
        d = sm.r - rec.ep_r
        st["smoother"] = {"rms_pos_change_m": float(np.sqrt(np.mean(np.sum(d ** 2, 1)))),
                          "mean_pos_sigma_forward_m": float(np.mean(np.linalg.norm(rec.ep_sigma[:, L.pos], axis=1))),
                          "mean_pos_sigma_smoothed_m": float(np.mean(np.linalg.norm(sm.sigma[:, L.pos], axis=1)))}
    st["mounting_check"] = _mounting_check(res)
    st["spp_invariant"] = _spp_invariant(res, use)
    if res.reference is not None:
        st["reference"] = _reference_stats(res)
        if res.reference_raw is not None and res.reference_raw is not res.reference:
            st["reference_as_given"] = _reference_stats(res, res.reference_raw)
        if res.config.outage.all_windows():
            st["outage"] = outage_stats(res)
    return st


def _spp_invariant(res, use) -> dict:
    """:func:`_spp_invariant_on` over the whole run; after a re-initialisation also over the
    epochs after the last one (``after_last_reinit``: the diverged span is in the first)."""
    out = _spp_invariant_on(res, use, -1)
    tr = res.init_info.get("integrity", {}).get("reinit_k", [])
    if tr:
        out["after_last_reinit"] = _spp_invariant_on(res, use, int(tr[-1]))
    return out


def _spp_invariant_on(res, use, k_from: int) -> dict:
    """Never worse than single-point positioning of the same GNSS data
    (:func:`deepnav.estimation.integrity.spp_invariant`), at the forward epochs with a valid
    fix that the filter was allowed to use (outage windows excluded). With a reference
    (taken, as in ``reference``, to describe the IMU point): 3-D rms of the forward
    posterior IMU position and of the fix moved to the IMU point (``r_spp - C_eb l_b``,
    filter attitude) against it, linearly interpolated. Without one: rms of filter antenna
    minus fix against ``sqrt 2`` x the fixes' predicted 3-D scatter
    ``sqrt(mean(2 sig_h^2 + sig_u^2))`` (the expected sigmas of ``spp_minus_filter``).
    The smoothed solution is reported too (``smoothed_*``) but the verdict is the forward's."""
    from ..estimation.integrity import spp_invariant
    rec = res.forward
    spp = res.spp
    eu = _rows(res, use)
    ok = spp.valid[eu] & np.all(np.isfinite(spp.r_e[eu]), 1)
    if res.withheld is not None:
        ok &= ~res.withheld
    ok &= rec.meas_idx > k_from                  # epochs after the re-start sample (engine index)
    j = np.flatnonzero(ok)
    if j.size == 0:
        return {"mode": "none", "n": 0, "ok": True, "note": "no usable fix"}
    lever = np.asarray(res.config.filter.lever_arm, float)
    rs_ant = spp.r_e[eu][ok]
    sm = res.smoothed
    note = None
    if res.reference is not None and _reference_is_input(res):
        note = "the reference is the GNSS input file itself: scatter form instead"
    elif res.reference is not None:
        ref = res.reference
        sow = res.sow0 + rec.t_meas[j]       # actual sample times (irregular logs: not k T)
        if ref.week0 != res.week0:
            sow = sow + (res.week0 - ref.week0) * 604800.0
        m = (sow >= ref.t[0]) & (sow <= ref.t[-1])
        if m.sum() >= 1:
            rr = np.stack([np.interp(sow[m], ref.t, ref.r_e[:, i]) for i in range(3)], 1)
            jm = j[m]
            rs_imu = rs_ant[m] - np.einsum("kij,j->ki", rec.ep_C[jm], lever)
            # filter and SPP share the broadcast datum: their common offset from the reference
            # (an RTK base's datum, a sea-level height) is removed first (process.reference_frame)
            off = np.median(rs_imu - rr, axis=0)
            out = spp_invariant(rec.ep_r[jm], rs_imu, rr + off)
            out["common_offset_enu_m"] = (_enu_of(rr[:1])[0].T @ off).tolist()
            if sm is not None:
                out["smoothed_rms_m"] = float(np.sqrt(np.mean(np.sum((sm.r[jm] - rr - off) ** 2, 1))))
            out["n"] = int(m.sum())
            return out
    exp_h, exp_u = _expected_sigmas(res, eu[ok])
    cov = np.zeros((j.size, 3, 3))
    cov[:, 0, 0] = cov[:, 1, 1] = exp_h ** 2
    cov[:, 2, 2] = exp_u ** 2
    out = spp_invariant(_ant(res, rec.ep_C[j], rec.ep_r[j]), rs_ant, None, cov)
    if sm is not None:
        out["smoothed_minus_spp_rms_m"] = float(np.sqrt(np.mean(np.sum((_ant(res, sm.C_nb[j], sm.r[j]) - rs_ant) ** 2,
                                                                       1))))
    out["n"] = int(j.size)
    if note:
        out["note"] = note
    return out


def _reference_is_input(res) -> bool:
    """``[run] reference`` names the very ``.pos`` the loose filter takes its fixes from
    (drive-0708 example): comparing the fixes with themselves says nothing."""
    import os
    g = res.config.gnss
    if g.format != "pos" or not res.config.reference or not getattr(g, "path", None):
        return False
    try:
        return os.path.samefile(res.config.reference, g.path)
    except OSError:
        return False


SIDESLIP_WARN_DEG = 5.0


def _mounting_check(res, min_speed: float = 3.0) -> dict:
    """What the solution says about the body axes against the direction of travel: with
    ``v_b = C_eb^T v`` (smoothed solution if any, else the forward epochs) at speeds above
    ``min_speed``, the median sideslip ``atan2(v_b_y, v_b_x)`` and climb angle
    ``atan2(-v_b_z, v_b_x)`` (deg). For a car (no sideslip, no climb along its own axes on
    average) they are the residual yaw and pitch mounting misalignment of the configured
    ``mount_rpy`` (positive: the body x axis points left of / below the travel direction).
    Not a filter estimate: the loose filter has no state for the mounting."""
    src = res.smoothed if res.smoothed is not None else None
    C = src.C_nb if src is not None else res.forward.ep_C
    v = src.v if src is not None else res.forward.ep_v
    vb = np.einsum("kji,kj->ki", C, v)
    m = np.hypot(vb[:, 0], vb[:, 1]) > min_speed
    if m.sum() < 10:
        return {"n": int(m.sum())}
    slip = np.degrees(np.arctan2(vb[m, 1], vb[m, 0]))
    climb = np.degrees(np.arctan2(-vb[m, 2], vb[m, 0]))
    return {"n": int(m.sum()), "source": "smoothed" if src is not None else "forward",
            "sideslip_median_deg": float(np.median(slip)), "sideslip_mad_deg": float(1.4826 * np.median(
                np.abs(slip - np.median(slip)))), "climb_median_deg": float(np.median(climb)),
            "climb_mad_deg": float(1.4826 * np.median(np.abs(climb - np.median(climb))))}


def _reference_stats(res, ref=None):
    """Forward solution (IMU reference point) minus the reference trajectory (``ref``, default
    the declared one), ENU, at the filter output times inside the reference span
    (reference positions linearly interpolated in ECEF; the reference is taken to describe
    the IMU point)."""
    ref = res.reference if ref is None else ref
    rec = res.forward
    sow = res.sow0 + rec.t
    if ref.week0 != res.week0:
        sow = sow + (res.week0 - ref.week0) * 604800.0
    m = (sow >= ref.t[0]) & (sow <= ref.t[-1])
    if not m.any():
        return {"n": 0, "note": "no overlap in time with the reference"}
    rr = np.stack([np.interp(sow[m], ref.t, ref.r_e[:, i]) for i in range(3)], 1)
    C = _enu_of(rr)
    d = np.einsum("kji,kj->ki", C, rec.r[m] - rr)
    return {"n": int(m.sum()), "rms_enu_m": np.sqrt(np.mean(d ** 2, 0)).tolist(),
            "max_h_m": float(np.max(np.hypot(d[:, 0], d[:, 1])))}


def summary_text(res: ProcessResult) -> str:
    s = res.stats
    L = []
    L.append(f"deepnav process '{s['name']}': {s['epochs']} GNSS epochs over {s['duration_s']:.1f} s, "
             f"init {s['init'].get('mode')} (heading {s['init'].get('heading_deg', float('nan')):.2f} deg from "
             f"{s['init'].get('heading_source')})")
    hy = s["init"].get("search_hypotheses")
    if hy:
        L.append(f"  heading search: hand-over after {s['init'].get('search_epochs')} GNSS epochs, sigma "
                 f"{s['init'].get('sigma_heading_deg', float('nan')):.2f} deg; hypotheses (heading deg: weight) "
                 + ", ".join(f"{y:+.1f}: {w:.3f}" for y, w in hy))
    if s["init"].get("presets"):
        L.append(presets_line({**s["init"]["presets"], "clock_model": s["init"].get("clock_model")}))
    if s["init"].get("time_offset"):
        L.append(summary_line(s["init"]["time_offset"]))
    gi = s["init"].get("gnss_input")
    if gi:                              # real receiver: systems, signals, ionosphere per system
        L.append(f"  GNSS {gi.get('format')}: systems {gi.get('systems_observed')} ({gi.get('freq')} frequency{', ' + gi['freq_reason'] if gi.get('freq_reason') else ''}); "
                 + "; ".join(f"{k}: {v}" for k, v in gi.get("iono", {}).items()))
    for k, lab in zip(("pr", "prr"), s.get("innovation_kinds", ("pr", "prr"))):
        d = s[f"innov_{k}"]
        if not d["n"]:
            continue                    # kind not used (e.g. no velocity input, no Doppler)
        L.append(f"  innovations {lab:3s}: n={d['n']} rejected={d['rejected']} normalized mean={d['mean']:+.3f} "
                 f"std={d['std']:.3f}")
    if "innov_tdcp" in s:
        d = s["innov_tdcp"]
        sl = (gi or {}).get("slips") or {}
        L.append(f"  TDCP rows: n={d['n']} normalized mean={d['mean']:+.3f} std={d['std']:.3f}, rejected "
                 f"{d['rejected']} (cycle slips found in the filter: gate and screen); receiver-side slip tests: "
                 + (", ".join(f"{k} {v}" for k, v in sl.get("by_test", {}).items()) or "none")
                 + f" over {sl.get('arcs_started', 0)} arcs (doppler: reported, the filter screens instead)")
    for tag in ("prior", "post"):
        d = s.get(f"spp_minus_filter_{tag}")
        if d:
            L.append(f"  SPP - filter ({tag}): rms horiz {d['rms_h_m']:.2f} m, vert {d['rms_u_m']:.2f} m "
                     f"(expected sigma h {d['expected_sigma_h_m_median']:.2f}, u {d['expected_sigma_u_m_median']:.2f} m); "
                     f"within 3 sigma {100 * d['frac_within_3sigma']:.1f} %")
    c = s["continuity"]
    L.append(f"  continuity: max position correction {c['max_pos_correction_m']:.3f} m "
             f"({c['max_normalized_pos_correction']:.2f} sigma), max velocity correction "
             f"{c['max_vel_correction_m_s']:.3f} m/s")
    for nm, e in s["instrument"].items():
        L.append(f"  {nm:4s} = {e['final']:+9.3f} +- {e['sigma_final']:.3f} {e['unit']} "
                 f"(prior sigma {e['sigma_initial']:.3f}; change over last 30 s {e['change_last_30s']:+.3f})")
    if s["init"].get("reference_declared"):
        L.append(reference_line(s["init"]["reference_declared"]))
    for key, lab in (("reference_as_given", "reference as given"), ("reference", "reference" if
                                                                      "reference_as_given" not in s else
                                                                      "reference, declared")):
        if key not in s:
            continue
        r = s[key]
        if r.get("n"):
            e, n_, u = r["rms_enu_m"]
            L.append(f"  {lab}: forward minus reference rms E {e:.3f} N {n_:.3f} U {u:.3f} m, max horizontal "
                     f"{r['max_h_m']:.2f} m ({r['n']} output rows)")
        else:
            L.append(f"  {lab}: {r.get('note', 'no overlap')}")
    ig = s["init"].get("integrity")
    if ig:
        q = ig.get("quality_rows", {})
        L.append(f"  integrity: {ig.get('n_divergence', 0)} divergence(s), {ig.get('n_reinit', 0)} re-initialisation(s)"
                 f" (recover {'on' if ig.get('recover', False) else 'off'}); output rows " +
                 ", ".join(f"{k} {v}" for k, v in q.items()))
        good = None
        for e in ig.get("events", []):
            if e["kind"] == "reinit":
                kept = f"of the last good epoch t={good:.3f} s" if good is not None else "of the segment start"
                L.append(f"    re-initialised at t={e['t']:.3f} s from the single-point fix (instrument estimates "
                         f"{kept} kept)")
            elif e["kind"] == "hole":
                good = e.get("good_epoch_t")
                L.append(f"    IMU log hole {e['firing_since']:.3f}-{e['t']:.3f} s (bridged with the last rate; the "
                         f"motion inside it is unknown): re-started at the next fix")
            else:
                good = e.get("good_epoch_t")
                L.append(f"    divergence declared at t={e['t']:.3f} s, reason {e['reason']} (window: accepted "
                         f"{e.get('accepted')}, rejected {e.get('rejected')}, NIS {e.get('nis', float('nan')):.1f} vs "
                         f"{e.get('nis_bound', float('nan')):.1f}, firing since {e.get('firing_since', float('nan')):.3f} s)"
                         + (f" {e['note']}" if "note" in e else ""))
    L.extend(adaptation_lines(s["init"].get("noise_adaptation")))
    if s["init"].get("imu_issues"):
        L.append(f"  IMU log: {s['init']['imu_quality']}")
    for key, val in s["init"].items():
        if key.startswith("loud_"):
            L.append(f"WARNING: {val}")
        elif key.startswith("warning_"):
            L.append(f"warning: {val}")
        elif key.startswith("note_"):
            L.append(f"warning: {val}")
    inv = s.get("spp_invariant")
    if inv and inv.get("mode") in ("reference", "scatter"):
        if inv["mode"] == "reference":
            co = inv.get("common_offset_enu_m")
            cot = f", their common offset E {co[0]:+.2f} N {co[1]:+.2f} U {co[2]:+.2f} m removed" if co else ""
            txt = (f"filter {inv['filter_rms_m']:.2f} m vs SPP {inv['spp_rms_m']:.2f} m 3-D rms against the reference "
                   f"({inv['n']} epochs{cot})")
        else:
            txt = (f"filter - SPP {inv['filter_minus_spp_rms_m']:.2f} m 3-D rms vs bound {inv['bound']:.2f} m "
                   f"(sqrt 2 x SPP predicted scatter {inv['spp_scatter_m']:.2f} m; {inv['n']} epochs)")
        if inv.get("note"):
            txt += f" [{inv['note']}]"
        L.append(("  never worse than SPP: ok, " if inv["ok"] else "WARNING: never-worse-than-SPP VIOLATED: ") + txt)
        a = inv.get("after_last_reinit")
        if a and a.get("mode") in ("reference", "scatter"):
            v = a["filter_rms_m"] if a["mode"] == "reference" else a["filter_minus_spp_rms_m"]
            L.append(f"    after the last re-initialisation ({a['n']} epochs): {'ok' if a['ok'] else 'VIOLATED'}, "
                     f"{v:.2f} m vs bound {a['bound']:.2f} m")
    mc = s.get("mounting_check", {})
    if "sideslip_median_deg" in mc:
        L.append(f"  mounting check ({mc['source']}, {mc['n']} epochs > 3 m/s): sideslip {mc['sideslip_median_deg']:+.2f} "
                 f"deg (MAD {mc['sideslip_mad_deg']:.2f}), climb along body x {mc['climb_median_deg']:+.2f} deg "
                 f"(MAD {mc['climb_mad_deg']:.2f})")
        # a steady sideslip of several degrees: the heading (or the mounting yaw) is off for a
        # vehicle that moves along its body x axis (drive-0708 with the lagging .pos
        # velocities used as they are: -13.1 deg, the heading silently 12 deg wrong)
        if abs(mc["sideslip_median_deg"]) > SIDESLIP_WARN_DEG and mc["sideslip_mad_deg"] < SIDESLIP_WARN_DEG:
            hint = (" ([gnss] use_vel = true: do the .pos velocities lag their positions? see vel_lag)"
                    if res.config.gnss.format == "pos" and res.config.gnss.use_vel else "")
            L.append(f"warning: the vehicle moves {mc['sideslip_median_deg']:+.1f} deg off its body x axis (median "
                     f"sideslip above {SIDESLIP_WARN_DEG:g} deg): the heading or the mounting yaw is wrong, unless the "
                     f"IMU is deliberately not aligned with the direction of travel{hint}")
    o = s.get("outage")
    if o and o.get("windows"):
        L.append(f"  outages ({len(o['windows'])} windows, error at the window end, horizontal):")
        for k, w in enumerate(o["windows"]):
            L.append(f"    {k:2d} [{w['start_sow']:.3f}, {w['end_sow']:.3f}] forward {w['forward_h_m']:7.2f} m "
                     f"(vel {w['forward_vel_m_s']:.2f} m/s)" + (f", smoothed {w['smoothed_h_m']:.3f} m"
                                                                if "smoothed_h_m" in w else ""))
        L.append(f"    mean forward {o['forward_mean_h_m']:.2f} m (max {o['forward_max_h_m']:.2f}), velocity "
                 f"{o['forward_mean_vel_m_s']:.2f} m/s" + (f"; smoothed {o['smoothed_mean_h_m']:.3f} m (mid-window "
                 f"max {o.get('smoothed_max_mid_h_m', float('nan')):.2f} m)" if "smoothed_mean_h_m" in o else ""))
        if "outside" in o:
            L.append(f"    outside the windows: {o['outside']['rms_h_m']:.3f} m rms horizontal, "
                     f"{o['outside']['rms_u_m']:.3f} m vertical ({o['outside']['n']} epochs)")
    return "\n".join(L)



def spp_comparison_table(res: ProcessResult):
    import pyarrow as pa
    rec = res.forward
    spp = res.spp
    sel = _rows(res, res.spp_k >= 1)          # SPP rows of the filter epochs, same order
    r_post = _ant(res, rec.ep_C, rec.ep_r)
    rs = spp.r_e[sel]
    okr = np.all(np.isfinite(rs), 1)
    C = _enu_of(np.where(okr[:, None], rs, r_post))
    d = np.einsum("kji,kj->ki", C, rs - r_post)
    return pa.table({"t_s": rec.t_meas, "gps_sow": res.sow0 + rec.t_meas,
                     "n_used": spp.n_used[sel], "pdop": spp.pdop[sel], "hdop": spp.hdop[sel], "vdop": spp.vdop[sel],
                     "d_e_m": d[:, 0], "d_n_m": d[:, 1], "d_u_m": d[:, 2],
                     "sig_h_m": _expected_sigmas(res, sel)[0], "sig_u_m": _expected_sigmas(res, sel)[1],
                     "filter_nmeas": rec.nmeas})
