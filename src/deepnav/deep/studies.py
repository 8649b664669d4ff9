"""The deep-coupling studies of ``deepnav deep`` (docs/deep.md): dynamics on the boost,
tracking threshold, navigation against the paper's claims, federated against
centralized, the oscillator's g-sensitivity. Lock verdict: :mod:`deepnav.deep`."""
from __future__ import annotations

import dataclasses

import numpy as np

from ..constants import C_LIGHT, G0
from .config import MODES, DeepConfig
from .loop import run_deep
from .simulation import simulate_deep


def _seeds(base: int, n: int):
    return np.random.SeedSequence(int(base)).spawn(int(n))


def _fresh(ss: np.random.SeedSequence) -> np.random.SeedSequence:
    """An unspawned copy of ``ss``: ``SeedSequence.spawn`` advances the object, so a
    simulation drawn twice from the same object would differ; a copy gives the same
    simulation every time (paired comparisons between variants)."""
    return np.random.SeedSequence(ss.entropy, spawn_key=ss.spawn_key, pool_size=ss.pool_size)


def _sims(sc, seeds, t_end):
    return [simulate_deep(sc, _fresh(s), t_end=t_end) for s in seeds]


def _kept(sims, cfg) -> bool:
    for k, sim in enumerate(sims):
        r = run_deep(sim, dataclasses.replace(cfg, stop_on_loss=True, record=False), seed=1000 + k)
        if not r.lock_kept:
            return False
    return True


def lowest_bandwidth(sims, mode: str, grid, **kw) -> float:
    """Narrowest PLL noise bandwidth on ``grid`` (ascending, Hz) at which ``mode`` keeps
    lock on every satellite for every simulation (NaN if none does)."""
    for bn in grid:
        if _kept(sims, DeepConfig(mode=mode, pll_bn_hz=float(bn), **kw)):
            return float(bn)
    return float("nan")


def variant_kw(label: str) -> dict:
    """DeepConfig keywords of a tracking variant label: a mode, ``ultra-known`` (ultra
    with the data bits known, pure PLL) -- ``ultra`` alone estimates them (Costas) -- or
    ``ultra-nc``, the non-coherent ultra-tight loop: no carrier-phase lock, so no bit
    estimate needed -- the vector mode's filter-driven carrier NCO, cross/dot FLL (atan:
    insensitive to a bit-sign change between intervals) and VDLL on 20-ms coherent
    intervals, one per data bit (bit-synchronous from the filter's time), at 50 Hz."""
    if label == "ultra-known":
        return {"mode": "ultra", "wipeoff": "known"}
    if label == "ultra-nc":
        return {"mode": "vector", "T": 0.02, "aid_rate_hz": 50.0}
    if label not in MODES:
        raise ValueError(f"tracking variant {label!r}: one of {', '.join(MODES)}, ultra-known, ultra-nc")
    return {"mode": label}


def lowest_cn0_offset(sims, mode: str, lo: float = -24.0, hi: float = 0.0, tol: float = 0.5, **kw) -> float:
    """Most negative C/N0 offset (dB, applied to every satellite's link budget) at which
    ``mode`` (a variant label, :func:`variant_kw`) keeps lock for every simulation
    (bisection; NaN if it fails at ``hi``, ``lo`` if it never fails)."""
    kw = {**variant_kw(mode), **kw}
    f = lambda d: _kept(sims, DeepConfig(cn0_offset_db=float(d), **kw))
    if not f(hi):
        return float("nan")
    if f(lo):
        return float(lo)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if f(mid):
            hi = mid
        else:
            lo = mid
    return float(hi)


def min_tracked_cn0(sim, n_channels: int = 12, t_settle: float = 1.0) -> float:
    """Lowest link-budget C/N0 (dB-Hz) of a visible satellite among the strongest
    ``n_channels`` over the span after ``t_settle`` (the satellite that sets the threshold)."""
    tb = sim.table
    j0 = int(round(t_settle * tb.rate_hz))
    c = np.where(tb.visible[j0:], tb.cn0_dbhz[j0:], np.inf)
    c = np.sort(c, axis=1)[:, ::-1]
    c = np.where(np.isfinite(c), c, np.nan)[:, :n_channels]
    return float(np.nanmin(c))


def dynamics_study(sc, n_seeds: int = 3, base_seed: int = 7, t_end: float = 150.0,
                   unaided_bn: float = 15.0, aided_bn: float = 3.0,
                   unaided_grid=(4.0, 5.0, 6.0, 8.0, 10.0, 12.5, 15.0, 18.0, 22.0),
                   aided_grid=(0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0), progress=None) -> dict:
    """Analysis (1): the boost [0, t_end]. Histories of one seed at the nominal bandwidths
    (unaided 3rd-order PLL ``unaided_bn``, aided ``aided_bn``) and, over all seeds, the
    narrowest bandwidth keeping lock in each mode."""
    sims = _sims(sc, _seeds(base_seed, n_seeds), t_end)
    hist = {}
    for mode, bn in (("unaided", unaided_bn), ("aided", aided_bn)):
        r = run_deep(sims[0], DeepConfig(mode=mode, pll_bn_hz=bn), seed=1000)
        hist[mode] = r
        if progress:
            progress()
    out = {"t_end_s": t_end, "n_seeds": n_seeds, "nominal_bn_hz": {"unaided": unaided_bn, "aided": aided_bn},
           "nominal_lock_kept": {m: bool(r.lock_kept) for m, r in hist.items()},
           "nominal_reacq": {m: int(r.n_reacq) for m, r in hist.items()},
           "nominal_slips": {m: int(r.n_slips) for m, r in hist.items()},
           "nominal_max_abs_dphi_cyc": {m: float(np.nanmax(np.abs(r.dphi_cyc))) for m, r in hist.items()},
           "nominal_rms_dphi_deg": {m: float(np.sqrt(np.nanmean(r.dphi_cyc.astype(float) ** 2)) * 360.0)
                                    for m, r in hist.items()}}
    out["lowest_bn_hz"] = {"unaided": lowest_bandwidth(sims, "unaided", unaided_grid),
                           "aided": lowest_bandwidth(sims, "aided", aided_grid)}
    if progress:
        progress()
    return out, hist


THRESHOLD_VARIANTS = ("unaided", "aided", "vector", "vector_pll", "ultra", "ultra-known", "ultra-nc")


def threshold_study(sc, n_seeds: int = 3, base_seed: int = 11, t_end: float = 150.0,
                    modes=THRESHOLD_VARIANTS, verdicts=("truth", "detector"), p_fa: float = 1e-3,
                    lo: float = -30.0, tol: float = 0.5, unaided_bn: float = 20.0, progress=None) -> dict:
    """Analysis (2): lowest C/N0 (offset bisection) at which each tracking variant keeps
    lock on all satellites over [0, t_end] for every seed, under each loss-of-lock verdict
    (package doc): ``truth`` (true errors beyond the discriminator ranges) and ``detector``
    (the receiver's own detectors, designed per mode for ``p_fa`` false alarms per second:
    the code-lock power detector with its window, the phase-lock indicator with its time
    constant; :mod:`deepnav.deep.config`). Gains over unaided in dB per verdict.

    ``unaided_bn``: PLL bandwidth of the unaided loop, which must keep lock through the
    boost at the nominal C/N0 for the threshold to exist (the CLI passes the narrowest
    bandwidth found by :func:`dynamics_study`); the other variants use their defaults.
    ``tol``: bisection resolution, dB (0.5: the aided gain sits near the issue's 6-dB
    target). ``lo``: the most negative offset searched (a variant still in lock there is reported
    as ``<=`` it, flag ``at_search_bound``)."""
    sims = _sims(sc, _seeds(base_seed, n_seeds), t_end)
    ref = min(min_tracked_cn0(s) for s in sims)
    cfg = {m: DeepConfig(**variant_kw(m), p_fa=p_fa, **({"pll_bn_hz": unaided_bn} if m == "unaided" else {}))
           for m in modes}
    out = {"t_end_s": t_end, "n_seeds": n_seeds, "weakest_nominal_cn0_dbhz": ref, "p_fa_per_second": p_fa,
           "detector_window_s": {m: c.detector_window for m, c in cfg.items()},
           "pld_time_constant_s": {m: (None if c.mode == "vector" else c.pld_time_constant_s)
                                   for m, c in cfg.items()},
           "search_bound_offset_db": lo, "resolution_db": tol,
           "pll_bn_hz": {m: (None if c.mode == "vector" else c.bn_hz) for m, c in cfg.items()},
           "T_s": {m: c.T_s for m, c in cfg.items()},
           "detector_threshold_dbhz": {m: c.detector_threshold_dbhz for m, c in cfg.items()},
           "verdicts": {}}
    for v in verdicts:
        off = {}
        for m in modes:
            kw = {"pll_bn_hz": unaided_bn} if m == "unaided" else {}
            off[m] = lowest_cn0_offset(sims, m, lo=lo, tol=tol, verdict=v, p_fa=p_fa, **kw)
            if progress:
                progress()
        res = {"lowest_offset_db": off, "threshold_cn0_dbhz": {m: ref + d for m, d in off.items()},
               "at_search_bound": {m: bool(d <= lo + 1e-9) for m, d in off.items()}}
        if "unaided" in off:
            res["gain_over_unaided_db"] = {m: off["unaided"] - d for m, d in off.items()}
        out["verdicts"][v] = res
    return out


def _nees_per_dof(r, dt: float, t_from: float = 100.0) -> dict:
    """Time-averaged NEES per degree of freedom of one run at the stored covariances
    (1 Hz) from ``t_from``: navigation block (position, velocity, attitude; 9 dof) and
    instrument block (the layout's instrument states). 1 = consistent, < 1 conservative."""
    from ..analysis.consistency import error_state, nees
    fr = r.filter_result
    L = fr.layout
    m = (fr.P_idx * dt >= t_from) & (fr.P_idx <= fr.out_idx[-1])
    if not m.any():
        return {"nees_nav_per_dof": float("nan"), "nees_instr_per_dof": float("nan")}
    e = error_state(r.errors, fr, fr.P_idx[m])
    P = fr.P_hist[m]
    nav = np.r_[np.arange(L.n)[L.pos], np.arange(L.n)[L.vel], np.arange(L.n)[L.att]]
    ins = np.array([s_ for s_ in L.param_index if s_ >= 0])
    return {"nees_nav_per_dof": float(np.mean(nees(e, P, nav)) / nav.size),
            "nees_instr_per_dof": float(np.mean(nees(e, P, ins)) / ins.size)}


def variant_config(label: str) -> DeepConfig:
    """DeepConfig of a navigation-study variant: a mode (``aided``), optionally with
    ``-federated`` (4 local filters, fusion-reset at 1 Hz: ``aided-federated``)."""
    if label in ("ultra-known", "ultra-nc"):
        return DeepConfig(**variant_kw(label))
    mode, _, rest = label.partition("-")
    if mode not in MODES or rest not in ("", "federated"):
        raise ValueError(f"variant {label!r}: expected MODE or MODE-federated, MODE one of {', '.join(MODES)}")
    return DeepConfig(mode=mode, filter="federated" if rest else "centralized")


def navigation_study(sc, n_seeds: int = 3, base_seed: int = 23, modes=("aided",), t_end=None,
                     progress=None, source=None) -> dict:
    """Analysis (3): the filter with tracking-loop measurements over the flight, per run
    the paper's claim metrics (:func:`deepnav.analysis.claims.claim_metrics`). ``modes``:
    variant labels (:func:`variant_config`); every variant sees the same simulations and
    tracking-noise seeds, so centralized and federated differ only by the filter.
    ``source``: passed to every :func:`run_deep` (None: correlator model; e.g. a
    :class:`deepnav.deep.samples.SampleSource`). A run ending before
    ``CLAIMS_MIN_DURATION`` (not every claim window covered) gets NaN claims, pass None."""
    from ..analysis.claims import CLAIMS, CLAIMS_MIN_DURATION, claim_metrics
    out = {"n_seeds": n_seeds, "modes": {}}
    runs = {}
    seeds = _seeds(base_seed, n_seeds)
    cfgs = {m: variant_config(m) for m in modes}
    for m in modes:
        per, short = [], False
        for k, s in enumerate(seeds):
            sim = simulate_deep(sc, _fresh(s), t_end=t_end)   # the same simulation for every variant
            r = run_deep(sim, cfgs[m], seed=2000 + k, source=source)
            try:
                cm = claim_metrics(r.errors, r.filter_result)
            except ValueError:                                # a claim window not covered
                if r.errors["t"][-1] >= CLAIMS_MIN_DURATION:
                    raise
                cm = {c.key: (float("nan"), float("nan")) for c in CLAIMS}
                short = True
            used = r.used
            pe = np.where(used, r.pr_err_m, np.nan)[:-1]
            qe = np.where(used, r.prr_err_m_s, np.nan)[:-1]
            per.append({"claims": {key: [float(v[0]), float(v[1])] for key, v in cm.items()},
                        "reacq": int(r.n_reacq), "slips": int(r.n_slips), "wall_s": float(r.wall_s),
                        "pr_err_rms_m": float(np.sqrt(np.nanmean(pe.astype(float) ** 2))),
                        "prr_err_rms_m_s": float(np.sqrt(np.nanmean(qe.astype(float) ** 2))),
                        "used_fraction": float(used.mean()),
                        "filter": r.stats["filter"], "fusions": r.stats["fusions"],
                        "final_pos_sigma_m": float(np.linalg.norm(r.filter_result.sigma[-1, :3])),
                        **_nees_per_dof(r, sim.truth.dt)})
            runs.setdefault(m, []).append(r)
            if progress:
                progress()
        summ = {}
        for c in CLAIMS:
            vals = np.array([p["claims"][c.key][0] for p in per])
            sig = np.array([p["claims"][c.key][1] for p in per])
            summ[c.key] = {"bound_si": c.bound_si, "p95": float(np.percentile(vals, 95)),
                           "max": float(vals.max()), "mean": float(vals.mean()),
                           "filter_3sigma_max": float(sig.max()),
                           "pass": None if short else bool(np.percentile(vals, 95) < c.bound_si)}
        out["modes"][m] = {"runs": per, "summary": summ,
                           "nees_nav_per_dof": float(np.mean([p["nees_nav_per_dof"] for p in per])),
                           "nees_instr_per_dof": float(np.mean([p["nees_instr_per_dof"] for p in per]))}
    return out, runs


def federated_study(sc, n_seeds: int = 3, base_seed: int = 31, periods=(0.01, 0.1, 1.0, 10.0),
                    groups: int = 4, per_channel_period: float | None = 1.0, mode: str = "aided",
                    t_end=None, progress=None) -> dict:
    """Federated against centralized in the closed deep loop: for each fusion period (s),
    ``groups`` local filters (fusion-reset), plus (``per_channel_period``) one local filter
    per channel, and the centralized filter, on the same simulations and tracking-noise
    seeds. Per variant, over the seeds and t >= 100 s:
    rms position / velocity error, the position NEES per degree of freedom
    (``mean(e^T P_pos^-1 e) / 3`` from the master's 3x3 position covariance at 1 Hz,
    1 for a consistent filter), the ratio of the master's position sigma to the
    centralized one, losses of lock, wall time."""
    variants = [("centralized", {})] + [(f"federated {p:g} s", {"filter": "federated", "fusion_period_s": float(p),
                                                                  "fed_groups": int(groups)}) for p in periods]
    if per_channel_period is not None:
        variants.append((f"federated {per_channel_period:g} s, per channel",
                         {"filter": "federated", "fusion_period_s": float(per_channel_period), "fed_groups": 10 ** 6}))
    acc = {name: {"pos2": [], "vel2": [], "nees": [], "sig": [], "losses": 0, "wall": []} for name, _ in variants}
    for k, s_ in enumerate(_seeds(base_seed, n_seeds)):
        sim = simulate_deep(sc, _fresh(s_), t_end=t_end)
        sig_c = None
        for name, kw in variants:
            r = run_deep(sim, DeepConfig(mode=mode, record=False, **kw), seed=3000 + k)
            e, fr = r.errors, r.filter_result
            w = e["t"] >= 100.0
            a = acc[name]
            a["pos2"].append(np.mean(np.sum(e["pos"][w] ** 2, axis=1)))
            a["vel2"].append(np.mean(np.sum(e["vel"][w] ** 2, axis=1)))
            jp = np.searchsorted(fr.out_idx, fr.P_idx)
            okp = (fr.P_idx * sim.truth.dt >= 100.0) & (jp < fr.out_idx.size)
            nees = [float(e["pos"][jj] @ np.linalg.solve(P[:3, :3], e["pos"][jj])) / 3.0
                    for jj, P in zip(jp[okp], fr.P_hist[okp])]
            a["nees"].append(np.mean(nees))
            sp = np.linalg.norm(fr.sigma[w][:, :3], axis=1)
            if name == "centralized":
                sig_c = sp
            a["sig"].append(float(np.mean(sp / sig_c)))
            a["losses"] += int(r.n_reacq + r.n_slips)
            a["wall"].append(r.wall_s)
            if progress:
                progress()
    out = {"n_seeds": n_seeds, "mode": mode, "groups": groups, "variants": {}}
    for name, _ in variants:
        a = acc[name]
        out["variants"][name] = {"pos_rms_m": float(np.sqrt(np.mean(a["pos2"]))),
                                 "vel_rms_m_s": float(np.sqrt(np.mean(a["vel2"]))),
                                 "pos_nees_per_dof": float(np.mean(a["nees"])),
                                 "pos_sigma_ratio": float(np.mean(a["sig"])),
                                 "losses": int(a["losses"]), "wall_s": float(np.mean(a["wall"]))}
    return out


def gsensitivity_study(sc, n_seeds: int = 3, base_seed: int = 41, gammas=(1e-10, 3e-10, 1e-9),
                       axis: int = 0, t_end: float = 150.0,
                       aided_grid=(3.0, 4.0, 6.0, 8.0, 10.0, 15.0), progress=None) -> dict:
    """Oscillator acceleration sensitivity on the boost (truth only; the filter does not
    model it): for each ``gamma`` (1/g, along body ``axis``, the thrust axis x by default)
    whether the aided 3-Hz loop and the vector loop keep lock on every satellite for every
    seed, the narrowest aided bandwidth on ``aided_grid`` that does, and (seed 1) the
    largest true phase error (aided), frequency error (vector) and clock-drift error of
    the filter. Same lock verdict as the other studies. Returns (results, {gamma: (aided,
    vector) DeepResult of seed 1})."""
    seeds = _seeds(base_seed, n_seeds)
    out = {"t_end_s": t_end, "n_seeds": n_seeds, "axis": "xyz"[axis], "gammas_per_g": list(gammas), "cases": {}}
    hist = {}
    for gam in gammas:
        gv = np.zeros(3)
        gv[axis] = gam
        sims = [simulate_deep(sc, _fresh(s_), t_end=t_end, g_sensitivity=gv) for s_ in seeds]
        case = {"aided_kept": _kept(sims, DeepConfig(mode="aided")),
                "vector_kept": _kept(sims, DeepConfig(mode="vector")),
                "aided_lowest_bn_hz": lowest_bandwidth(sims, "aided", aided_grid)}
        ra = run_deep(sims[0], DeepConfig(mode="aided"), seed=1000)
        rv = run_deep(sims[0], DeepConfig(mode="vector"), seed=1000)
        case["aided_max_abs_dphi_cyc"] = float(np.nanmax(np.abs(ra.dphi_cyc)))
        case["vector_max_abs_df_hz"] = float(np.nanmax(np.abs(rv.df_hz)))
        case["aided_max_clock_drift_err_m_s"] = float(np.abs(ra.errors["clock"][:, 1]).max())
        case["vector_max_clock_drift_err_m_s"] = float(np.abs(rv.errors["clock"][:, 1]).max())
        span = sims[0].truth.t <= t_end
        case["clock_drift_swing_m_s"] = float(C_LIGHT * gam * np.ptp(sims[0].truth.f_b[span, axis]) / G0)
        out["cases"][f"{gam:g}"] = case
        hist[f"{gam:g}"] = (ra, rv)
        if progress:
            progress()
    return out, hist
