"""Real receivers: u-blox UBX logs and multi-GNSS RINEX 3 observations for ``deepnav process``.

Reading (:func:`read_signal_obs`): a ``.ubx`` log (:func:`deepnav.gnss.ubx.read_ubx`:
observations, the log's own decoded ephemerides, NAV-PVT, receiver sigmas) or a RINEX
(2 or 3) observation file + navigation file. An optional extra navigation file is merged with the
log's ephemerides (records appended, header ionosphere / time corrections of the log kept
and the file's added where the log has none). The code measurement of every cell
(epoch, satellite) is chosen by :func:`deepnav.gnss.spp_signals.select_code_obs`, the
SPP's own signal table (one signal per system in preference order, ``freq = 'dual'``: the
ionosphere-free pair where both are observed; ``'auto'``, the default, chooses as ``deepnav
spp`` does, :func:`deepnav.gnss.freq_policy.resolve_freq`, and ``info['freq']`` / ``info
['freq_reason']`` say what and why), for the systems of ``[gnss] systems``.
Pseudorange rate ``-lambda D`` with the wavelength of each signal (IF-combined with the
code pair).

Tight measurements (:func:`signal_epochs`), per cell, ECEF, metres::

    PR_c  = PR + c (dt_s - g) - I - T             g = a1 g1 - a2 g2 (spp_signals.group_delay_s)
    PRR_c = PRR + c ddt_s

with ``g`` the signal's broadcast group delay (GPS TGD x gamma, Galileo BGD, BeiDou
TGD1/TGD2/0; unknown = 0 with ``gd_unknown_sigma`` added); ``I`` (single frequency only)
from the system's broadcast model (GPS Klobuchar; BeiDou Klobuchar for BeiDou and, when
the GPS coefficients are absent -- a 134-s u-blox log never holds GPS subframe 4 page 18 --
for every system), scaled by ``(f_ref / f)^2``; no model at all: ``I = 0`` and the
variance ``(iono_sigma F(el) (F_L1/f)^2)^2`` is added (``F`` the single-layer
obliquity). ``T`` Saastamoinen + Niell. These corrections and the elevation are those of
:mod:`deepnav.gnss.spp_batch` evaluated at the SPP position of the epoch (the same code
the SPP runs). :func:`deepnav.gnss.preprocess.prepare_tight` gives the satellite states
in the filter frame, the satellite clock and the per-measurement system index; its
legacy ``TGD`` term is replaced by ``g``.

Weights (the SPP's model with the process's sigmas)::

    sigma_PR^2  = nf (pr_sigma^2 + (pr_sigma_el / sin el)^2) + sigma_eph^2 + (0.1 I)^2 + (0.05 T)^2
                  + sum_i c_i^2 (cn0_sigma^2 10^((cn0_ref - C/N0_i)/10) + std_i^2) + sigma_I^2 + sigma_g^2
    sigma_PRR^2 = nf_r (prr_sigma^2 + (prr_sigma_el / sin el)^2) + (lambda sigma_D)^2

``nf = a1^2 + a2^2`` (1 single frequency), ``std_i`` the receiver-reported code sigma
(u-blox prStdev, ``use_rcv_std``), ``sigma_D`` the reported Doppler sigma.

Inter-system biases: the filter gets one ``isb_X`` state per system present beyond the
reference (the first of 'GECRJ' present), :func:`isb_layout`; initialised from the SPP's
per-system clocks (:func:`isb_from_spp`).
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from ..constants import C_LIGHT, SECONDS_PER_WEEK
from ..io.errors import InputError
from .config import GnssSource
from .phase_input import phase_breaks, tdcp_inputs

__all__ = ["SignalPrep", "read_signal_obs", "merge_nav", "signal_spp", "signal_epochs", "isb_layout",
           "isb_from_spp", "take_code"]


def merge_nav(a, b):
    """One :class:`~deepnav.gnss.ephemeris.NavigationData` with the records of ``a`` then
    ``b``; header maps (``iono``, ``time_corr``) of ``a`` win, ``b`` fills the gaps."""
    arrays = {f.name: np.concatenate([getattr(a, f.name), getattr(b, f.name)])
              for f in dataclasses.fields(a) if isinstance(getattr(a, f.name), np.ndarray)}
    iono = {**dict(b.iono or {}), **dict(a.iono or {})}
    tc = {**dict(b.time_corr or {}), **dict(a.time_corr or {})}
    leap = a.leap_seconds if a.leap_seconds is not None else b.leap_seconds
    return dataclasses.replace(a, **arrays, iono=iono, time_corr=tc, leap_seconds=leap,
                               source=f"{a.source} + {b.source}")


def take_code(code, rows=None, cols=None):
    """A :class:`~deepnav.gnss.spp_signals.CodeObs` restricted to ``rows`` (epochs) and/or
    ``cols`` (satellites)."""
    ch = {}
    for f in dataclasses.fields(code):
        v = getattr(code, f.name)
        if v is None:
            continue
        if rows is not None:
            v = v[rows]
        if cols is not None:
            v = v[:, cols]
        ch[f.name] = v
    return dataclasses.replace(code, **ch)


def read_signal_obs(src: GnssSource):
    """Read the observations of ``src`` (``format = 'ubx'``, or ``'rinex'``: RINEX 2 or 3
    observations + navigation file). Satellites without a broadcast ephemeris are dropped
    (listed in ``info['observed_without_ephemeris']``). Returns ``(week0, sow (E,), sats,
    code (CodeObs), nav, pvt or None, info)``."""
    from ..gnss.errors import FormatError
    from ..gnss.rinex_nav import read_rinex_nav
    from ..gnss.spp_signals import select_code_obs
    if src.format == "ubx":
        from ..gnss.ubx import read_ubx
        if not os.path.isfile(src.path):
            raise InputError(src.path, None, None, "file not found")
        try:
            log = read_ubx(src.path)
        except OSError as e:
            raise InputError(src.path, None, None, f"cannot read: {e}") from None
        obs, nav, std, pvt = log.obs, log.nav, log.std, log.pvt
        if src.nav:
            if not os.path.isfile(src.nav):
                raise InputError(src.nav, None, None, "file not found")
            nav = merge_nav(nav, read_rinex_nav(src.nav))
        what = "u-blox UBX"
    else:
        from ..gnss.rinex_obs import read_rinex_obs
        obs = read_rinex_obs(src.obs)
        nav = read_rinex_nav(src.nav)
        std, pvt, what = None, None, f"RINEX {obs.version:.2f}"
    dcb_rep = None
    if src.dcb:                      # C/A code made P1-equivalent (deepnav.gnss.dcb)
        from ..gnss.dcb import apply_p1c1, read_code_dcb
        if not os.path.isfile(src.dcb):
            raise InputError(src.dcb, None, "gnss.dcb", "file not found")
        obs, dcb_rep = apply_p1c1(obs, read_code_dcb(src.dcb))
    if not obs.n_epochs:
        raise FormatError(src.path or src.obs, None, None, "no observation epoch")
    from ..gnss.nav_plausibility import check_coverage
    # a navigation file of another day: the same error line as `deepnav spp`
    check_coverage(nav, obs.week, obs.sow, src.nav or src.path, src.obs or src.path)
    from ..gnss.freq_policy import resolve_freq
    fc = resolve_freq(src.freq, obs, nav, src.systems, dcb=bool(src.dcb), std=std if src.use_rcv_std else None)
    dual = fc.dual
    sats, code = select_code_obs(obs, src.systems, dual=dual, doppler_if=True,
                                 std=std if src.use_rcv_std else None, with_phase=src.use_tdcp)
    have = np.isfinite(code.pr).any(0)
    if not have.any():
        raise InputError(src.path or src.obs, None, "gnss.systems",
                         f"no code measurement of the systems {src.systems!r} in the file")
    with_eph = set(nav.satellites())
    no_eph = [s for j, s in enumerate(sats) if have[j] and s not in with_eph]
    have &= np.array([s in with_eph for s in sats], bool)
    if not have.any():
        raise InputError(src.nav or src.path, None, None,
                         f"no broadcast ephemeris for any observed satellite of {src.systems!r}")
    cols = np.flatnonzero(have)
    sats = tuple(sats[j] for j in cols)
    code = take_code(code, cols=cols)
    slips = None
    if src.use_tdcp:
        if code.phase is None or not np.isfinite(code.phase).any():
            raise InputError(src.path or src.obs, None, "gnss.use_tdcp",
                             "no carrier phase of the selected signals in the file (TDCP needs L observations)")
        slips = phase_breaks(obs, sats, code)
    week0 = int(obs.week[0])
    sow = (obs.week - week0) * float(SECONDS_PER_WEEK) + obs.sow
    info = {"format": what, "systems_requested": src.systems, "freq": fc.name,
            "freq_reason": f"{src.freq}: {fc.reason}",
            "systems_observed": "".join(s for s in "GEC" if any(x[0] == s for x in sats)),
            "ephemerides": {s: int(np.sum(nav.system == s)) for s in "GEC"},
            "signals": code.counts(sats), "observed_without_ephemeris": no_eph}
    if dcb_rep is not None:
        info["dcb"] = dict(dcb_rep, file=os.path.basename(src.dcb))
    if slips is not None:
        code = dataclasses.replace(code, phase_breaks=slips.breaks)
        info["slips"] = slips.summary
    return week0, np.asarray(sow, float), sats, code, nav, pvt, info


@dataclass(frozen=True)
class SignalPrep:
    """What the tight-measurement builder needs from the SPP step: the epochs' code
    selection (rows of the used epochs), the SPP configuration and the receiver clock
    offset of each epoch's tag ``rx_clock_s`` (s, the SPP's reference clock / c, held over
    epochs without a fix)."""

    code: object
    spp_cfg: object
    rx_clock_s: np.ndarray | None = None


def _dual(gnss) -> bool:
    """The frequency treatment :func:`read_signal_obs` chose (``input_info['freq']``)."""
    return (getattr(gnss, "input_info", None) or {}).get("freq") == "dual"


def _spp_config(g: GnssSource, sys_present: str, dual: bool = False):
    from ..gnss.spp import SppConfig
    return SppConfig(el_mask=g.el_mask, iono=g.iono, tropo=g.tropo, prr_sigma_m_s=g.prr_sigma,
                     systems=sys_present, iono_free=dual, doppler_if=True,
                     iono_sigma_zenith_m=g.iono_sigma, sigma_cn0_m=g.cn0_sigma, cn0_ref_dbhz=g.cn0_ref,
                     use_rcv_std=g.use_rcv_std)


def signal_spp(cfg, gnss, ge, offset_s):
    """The SPP of the used epochs ``ge`` with the signals of ``gnss.code`` (the same
    systems, signals, group delays and ionosphere treatment as the filter), measurements
    moved to the IMU sample time (``PR - PRR dt``, tag ``s - dt``). Returns ``(spp, prep)``
    with ``prep = (pr_e, prr_e, tag_e, SignalPrep)`` (run.py's tuple)."""
    from ..gnss.spp import solve_spp
    systems = "".join(s for s in "GEC" if any(x[0] == s for x in gnss.sats))
    scfg = _spp_config(cfg.gnss, systems, _dual(gnss))
    code = take_code(gnss.code, rows=ge)
    sow_e = gnss.sow[ge]
    pr_e = gnss.pr[ge] - np.where(np.isfinite(gnss.prr[ge]), gnss.prr[ge], 0.0) * offset_s[ge, None]
    prr_e = gnss.prr[ge]
    tag_e = sow_e - offset_s[ge]
    rate_geo = _geometric_rates(gnss, code, sow_e, scfg, offset_s[ge])
    pr_e = pr_e - rate_geo * offset_s[ge, None]
    spp = solve_spp(gnss.week0, tag_e, gnss.sats, pr_e, gnss.nav, scfg,
                    prr=prr_e if np.isfinite(prr_e).any() else None, code=dataclasses.replace(code, pr=pr_e))
    clk = np.asarray(spp.clk_m, float) / C_LIGHT
    okc = np.isfinite(clk)
    rx = np.interp(np.arange(clk.size), np.flatnonzero(okc), clk[okc]) if okc.any() else np.zeros(clk.size)
    moved = dict(pr=pr_e)
    if code.phase is not None:        # the carrier phase moved like the code (TDCP)
        moved["phase"] = code.phase - (np.where(np.isfinite(prr_e), prr_e, 0.0) + rate_geo) * offset_s[ge, None]
    return spp, (pr_e, prr_e, tag_e, SignalPrep(dataclasses.replace(code, **moved), scfg, rx))


def _geometric_rates(gnss, code, sow_e, scfg, dt):
    """(E,S) m/s range rate ``v_s . u + cddt`` of the cells WITHOUT a Doppler (0 elsewhere), to move
    their code and phase to the IMU sample time like ``PR - PRR dt`` moves the others: the
    satellite's broadcast velocity along the line of sight from a first single-point
    solution at the GNSS tags, plus the receiver clock drift from that solution's clocks
    (differenced; ``cddt``, m/s), (the receiver's own velocity taken as 0: its share is
    ``|v_r| dt``, 0.6 m at 30 m/s and 20 ms; a receiver without Doppler is mostly a
    geodetic station). Zero when every cell has a Doppler or no offset exceeds 1 us."""
    from ..gnss.spp import satellite_states_at_transmit, solve_spp
    E, S = code.pr.shape
    no_rate = np.isfinite(code.pr) & ~np.isfinite(code.prr)
    if not no_rate.any() or not np.any(np.abs(dt) > 1e-6):
        return np.zeros((E, S))
    sol = solve_spp(gnss.week0, sow_e, gnss.sats, code.pr, gnss.nav, scfg, code=code)
    r = np.asarray(sol.r_e, float)
    ok = np.all(np.isfinite(r), axis=1)
    if not ok.any():
        return np.zeros((E, S))
    r = np.where(ok[:, None], r, np.median(r[ok], axis=0))
    st = satellite_states_at_transmit(gnss.nav, gnss.sats, gnss.week0, sow_e, code.pr)
    los = st["pos"] - r[:, None, :]
    los /= np.maximum(np.linalg.norm(los, axis=-1, keepdims=True), 1.0)
    # + the receiver clock drift (m/s): the clock term moves by cddt dt as well (a free-running
    # oscillator at 418 m/s, station 0759: 8 m over 20 ms, common to all satellites)
    clk = np.asarray(sol.clk_m, float)
    okc = np.isfinite(clk)
    drift = np.zeros(E)
    if okc.sum() >= 2:
        ts = np.asarray(sow_e, float)[okc]
        drift = np.interp(sow_e, 0.5 * (ts[1:] + ts[:-1]), np.diff(clk[okc]) / np.diff(ts))
    rate = np.einsum("esi,esi->es", np.nan_to_num(st["vel"]), los) + drift[:, None]
    return np.where(no_rate & np.isfinite(rate), rate, 0.0)


def signal_epochs(cfg, gnss, prep, use, k, t0, T, r_apx, info, t_epoch=None):
    """Tight epochs (:class:`~deepnav.estimation.engine.GnssEpochs`) of the used epochs
    (``use`` over the SPP rows) with the signal-aware corrections and weights (module doc).
    Returns ``(ep, pr_sigma (K,S), prr_sigma (K,S), el (K,S))``; ``info`` receives the
    ionosphere treatment per system; ``t_epoch (K,)`` the actual processing time of each
    epoch's IMU sample (irregular logs: not ``k T``; it sets the Earth rotation during the
    signal's flight)."""
    from ..gnss import spp_signals as sg
    from ..gnss.preprocess import prepare_tight
    from ..gnss.spp import _iono_models, satellite_states_at_transmit
    from ..gnss.spp_batch import IONO_NONE, Batch, _corrections, _variance
    from ..time import GpsTime
    pr_e, prr_e, tag_e, sp = prep
    g = cfg.gnss
    code = take_code(sp.code, rows=use)
    pr, prr, tag = pr_e[use], prr_e[use], tag_e[use]
    no_rate = ~np.isfinite(prr)
    if t_epoch is not None and sp.rx_clock_s is not None:
        # the tag is receiver time: the reception instant is t_tag - dt_r. prepare_tight's
        # Earth-rotation angle w (t_k - t_tx) must use the flight time PR/c - dt_r + dt_s, not
        # PR/c + dt_s: a u-blox clock 1.5 ms off turns the satellites by 1e-7 rad (~2.7 m,
        # 0.1-0.5 m along the line of sight, a bias of the solution against the SPP)
        t_epoch = np.asarray(t_epoch, float) - sp.rx_clock_s[use]
    ep = prepare_tight(gnss.week0, tag, k, gnss.sats, pr, np.where(no_rate, 0.0, prr), gnss.nav, t0, None, "e",
                       T, g.pr_sigma, g.prr_sigma, iono=False, tropo=False, t_epoch=t_epoch)
    E, S = pr.shape
    st = satellite_states_at_transmit(gnss.nav, gnss.sats, gnss.week0, tag, pr)
    sig1, sig2 = np.asarray(code.sig1), np.asarray(code.sig2)
    f1, dual, a1, a2 = sg.combination(sig1, sig2)
    gd = a1 * sg.group_delay_s(sig1, gnss.nav, st["rec"]) - a2 * np.where(
        dual, sg.group_delay_s(sig2, gnss.nav, st["rec"]), 0.0)
    unknown = ~np.isfinite(gd) & ep.ok
    # prepare_tight applied the record's legacy TGD: replace it by the signal's group delay
    d_gd = C_LIGHT * (np.nan_to_num(st["tgd"]) - np.nan_to_num(gd))
    scfg = sp.spp_cfg
    imod, klob, bklob = _iono_models(gnss.nav, scfg.systems, scfg)
    imodel = np.array([imod[s[0]][0] if s[0] in imod else IONO_NONE for s in gnss.sats])
    imodel = np.where(dual, IONO_NONE, imodel[None, :])
    tow = np.mod(tag, SECONDS_PER_WEEK)
    td = GpsTime(gnss.week0, float(tag[0])).to_datetime()
    import datetime as _dt
    doy = (td - _dt.datetime(td.year, 1, 1)).total_seconds() / 86400.0 + 1.0 + (tag - tag[0]) / 86400.0
    rs = np.where(ep.ok[..., None], st["pos"], np.array([2.6e7, 0.0, 0.0]))
    b = Batch(rs=rs, freq=f1, imodel=imodel, tow=tow, doy=doy, klob=klob, bklob=bklob,
              sclk=np.zeros((E, S)), nf=a1 * a1 + a2 * a2, var_fix=np.zeros((E, S)))
    e_all = np.arange(E)
    X = np.asarray(r_apx, float)
    el, az, iono, tropo, var_i, _, okp, _ = _corrections(b, dataclasses.replace(scfg, tropo=g.tropo), e_all, X)

    def extra(cn0, std):
        v = np.zeros((E, S))
        c = np.asarray(cn0, float)
        v += np.where(np.isfinite(c), g.cn0_sigma ** 2 * 10.0 ** ((g.cn0_ref - np.nan_to_num(c)) / 10.0), 0.0)
        if g.use_rcv_std:
            sd = np.asarray(std, float)
            v += np.where(np.isfinite(sd), sd * sd, 0.0)
        return v
    var_fix = a1 * a1 * extra(code.cn0_1, code.std1) + a2 * a2 * extra(code.cn0_2, code.std2)
    b.var_fix = var_fix + np.where(unknown, scfg.gd_unknown_sigma_m ** 2, 0.0)
    vcfg = dataclasses.replace(scfg, sigma_a_m=g.pr_sigma, sigma_b_m=g.pr_sigma_el)
    var = _variance(b, vcfg, e_all, el, iono, tropo, var_i, okp)
    pr_c = ep.pr + d_gd - iono - tropo

    sel = np.sin(np.clip(el, np.deg2rad(1.0), None))
    rvar = (a1 * a1 + a2 * a2) * (g.prr_sigma ** 2 + (g.prr_sigma_el / sel) ** 2)
    if g.use_rcv_std and code.prr_std is not None:
        q = np.asarray(code.prr_std, float)
        rvar = rvar + np.where(np.isfinite(q), q * q, 0.0)
    ok = ep.ok & np.isfinite(pr_c) & np.isfinite(var) & okp[:, None]
    ph = {}
    if g.use_tdcp and code.phase is not None:
        # the phase was moved to the IMU sample time with the code (signal_spp)
        adr, adr_sig, brk = tdcp_inputs(g, code, np.zeros((E, S)), np.zeros(E), el)
        # ADR_c = Phi + c (dt_s - g) + I - T: the pseudorange's corrections with the phase sign of I
        adr_c = adr + (ep.pr - pr) + d_gd + iono - tropo
        cont = np.ones((E, S), bool)
        cont[1:] = (brk[1:] == brk[:-1]) & (st["rec"][1:] == st["rec"][:-1])
        good = ok & np.isfinite(adr_c) & (adr_sig > 0)
        ph = dict(adr=np.where(good, adr_c, np.nan), adr_sigma=np.where(good, adr_sig, 0.0), adr_cont=cont)
        info.setdefault("gnss_input", dict(gnss.input_info or {}))["phase_cells"] = int(good.sum())
    ep = dataclasses.replace(ep, pr=np.where(ok, pr_c, 0.0), ok=ok, **ph)
    prs = np.sqrt(var)
    prrs = np.where(no_rate, 0.0, np.sqrt(rvar))
    ion = {s: ("ionosphere-free where two frequencies, else " if _dual(gnss) else "") + imod[s][1]
           for s in imod}
    info.setdefault("gnss_input", dict(gnss.input_info or {}))["iono"] = ion
    info["gnss_input"]["group_delay_unknown_cells"] = int(unknown.sum())
    info["gnss_input"]["pr_sigma_median_m"] = {s: float(np.median(prs[:, c][ok[:, c]])) for s in scfg.systems
                                               if (c := np.array([x[0] == s for x in gnss.sats])).any()
                                               and ok[:, c].any()}
    return ep, prs, prrs, np.where(ok, el, np.nan)


def isb_layout(layout, sats):
    """``layout`` with an ``isb_X`` block for every system of ``sats`` beyond the first of
    'GECRJ' present (the reference clock), in the canonical block order."""
    from ..estimation.layout import BLOCKS, SYSTEMS, StateLayout
    present = [c for c in SYSTEMS if any(str(s)[:1] == c for s in sats)]
    extra = [f"isb_{c}" for c in present[1:] if f"isb_{c}" not in layout.blocks]
    if not extra:
        return layout
    blocks = set(layout.blocks) | set(extra)
    return StateLayout(tuple(b for b in BLOCKS if b in blocks))


def isb_from_spp(spp, rows) -> np.ndarray:
    """(5,) initial inter-system biases (m, 'GECRJ' order) relative to the reference
    system: median over the SPP ``rows`` of ``clk_X - clk_ref`` (0 where unknown)."""
    from ..estimation.layout import SYSTEMS
    out = np.zeros(5)
    cs = getattr(spp, "clk_sys_m", None) or {}
    present = [c for c in SYSTEMS if c in cs]
    if len(present) < 2:
        return out
    ref = np.asarray(cs[present[0]])[rows]
    for c in present[1:]:
        d = np.asarray(cs[c])[rows] - ref
        d = d[np.isfinite(d)]
        if d.size:
            out[SYSTEMS.index(c)] = float(np.median(d[: min(d.size, 20)]))
    return out
