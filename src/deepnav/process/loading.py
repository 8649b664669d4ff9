"""Inputs: the IMU log and the GNSS measurements named by the config, and the
GNSS-epoch -> IMU-sample time alignment."""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from ..io.errors import InputError
from .config import GnssSource, ImuSource
from .geometry import _enu_of
from .gnss_input import read_signal_obs, take_code
from .imu_check import check_imu_units

__all__ = ["GnssData", "nav_from_psins_eph", "load_imu", "load_gnss", "align_epochs", "FixSolution",
           "load_pos_fixes"]


@dataclass(frozen=True)
class GnssData:
    """Dense GNSS measurements: ``week0``; ``sow (E,)`` receiver tags (s of week0);
    ``sats (S,)``; ``pr (E,S)`` m, ``prr (E,S)`` m/s (NaN absent); ``nav`` broadcast source.
    Real receivers (u-blox log, RINEX 3, :mod:`deepnav.process.gnss_input`): ``code`` the
    :class:`~deepnav.gnss.spp_signals.CodeObs` of every cell (signals, C/N0, receiver
    sigmas; ``pr``/``prr`` are its code and rate), ``pvt`` the receiver's NAV-PVT (or None),
    ``input_info`` what was read; None for the legacy GPS L1 path."""

    week0: int
    sow: np.ndarray
    sats: tuple
    pr: np.ndarray
    prr: np.ndarray
    nav: object
    source: str = ""
    code: object = None
    pvt: dict | None = None
    input_info: dict | None = None


def nav_from_psins_eph(eph: dict, source: str = "psins"):
    """:class:`~deepnav.gnss.ephemeris.NavigationData` from PSINS ``ephs`` columns
    (:data:`deepnav.io.psins.EPHS_COLUMNS`, GPS LNAV). A zero fit interval means the
    standard 4 h. Each row must pass :func:`deepnav.gnss.nav_plausibility.check_record`
    (finite values, the GPS orbit band, e in [0, 0.1), word ranges): else an
    :class:`InputError` naming ``source`` (the .mat file), the row and the field."""
    from ..gnss.ephemeris import NavigationData
    from ..gnss.nav_plausibility import check_record
    recs = []
    for i in range(len(eph["prn"])):
        wk = int(eph["week"][i])
        fit = float(eph["fit_interval"][i])
        recs.append(dict(
            system="G", nav_type="LNAV", prn=int(eph["prn"][i]), toe_week=wk, toc_week=wk,
            toe_sow=float(eph["toe"][i]), toe_sys=float(eph["toe"][i]), toc_sow=float(eph["toc"][i]),
            sqrt_a=float(eph["sqrt_a"][i]), e=float(eph["e"][i]), i0=float(eph["i0"][i]),
            omega0=float(eph["omega0"][i]), omega=float(eph["omega"][i]), m0=float(eph["m0"][i]),
            delta_n=float(eph["delta_n"][i]), omega_dot=float(eph["omega_dot"][i]),
            idot=float(eph["i_dot"][i]), cuc=float(eph["cuc"][i]), cus=float(eph["cus"][i]),
            crc=float(eph["crc"][i]), crs=float(eph["crs"][i]), cic=float(eph["cic"][i]),
            cis=float(eph["cis"][i]), af0=float(eph["af0"][i]), af1=float(eph["af1"][i]),
            af2=float(eph["af2"][i]), tgd=float(eph["tgd"][i]), health=int(eph["health"][i]),
            iode=int(eph["iode"][i]), fit_interval_s=(fit if fit > 0 else 4.0) * 3600.0))
        _check_psins_eph(recs[-1], eph, i, source, check_record)
    return NavigationData.from_records(recs, source=source)


def _check_psins_eph(rec, eph, i, source, check_record):
    """One PSINS ``ephs`` row through the RINEX plausibility bounds (its IODC taken as the
    IODE: the PSINS columns carry one issue of data)."""
    r = dict(rec, week=rec["toe_week"], iodc=float(eph["iode"][i]), health=float(eph["health"][i]),
             iode=float(eph["iode"][i]))
    bad = check_record(r)
    if bad is not None:
        raise InputError(source, None, f"ephs row {int(eph['row'][i]) if 'row' in eph else i + 1} {bad[0]}", f"implausible ephemeris of G{rec['prn']:02d}: "
                         f"{bad[1]}")


def _require_file(path, what):
    if not path:
        raise InputError("<config>", None, what, "no file given")
    if os.path.isdir(path):
        raise InputError(path, None, what, "is a directory, not a file")
    if not os.path.isfile(path):
        raise InputError(path, None, None, "file not found")


def load_imu(src: ImuSource, week0: int | None = None, leap_s: int | None = None, info: dict | None = None):
    """The IMU log (:class:`~deepnav.io.imu_readers.ImuLog`, body FRD, ``t`` in GPS
    seconds of week ``week0`` (the GNSS week), after ``time_offset``).

    Time scales of a CSV (``[imu.layout] time_scale``): ``gps_sow`` as is; ``rel``
    plus ``time_offset`` (the GPS second of week of the relative origin);
    ``gps_week_sow`` (week column), ``gpst_unix`` (GPST as Unix seconds, RTKLIB),
    ``utc_unix`` (UTC Unix seconds + GPST-UTC leap seconds: ``leap_s`` from the
    navigation header, else the table of :mod:`deepnav.time` at the first stamp) and
    ``tag`` (the IMU tick through the RTKLIB ``.tag`` file, :mod:`deepnav.io.timetag`)
    are absolute and need ``week0``. ``mount_rpy`` rotates the increments into the
    body axes (``v_b = C v_imu``, see :class:`ImuSource`). ``info`` (a dict) receives
    the tag fit and the conversions made."""
    from ..io.imu_readers import read_imu_csv
    from ..io.psins import read_psins_imu, read_psins_tc_mat
    from ..io.timetag import GPST_UNIX_OFFSET, stamp_stream_lines
    info = {} if info is None else info
    _require_file(src.path, "imu.path")
    if src.format == "psins_mat":
        log = read_psins_tc_mat(src.path, on_bad=src.on_bad).imu
    elif src.format == "psins_imu":
        log = read_psins_imu(src.path, on_bad=src.on_bad)[0]
    else:
        log = read_imu_csv(src.path, src.layout, on_bad=src.on_bad, body="frd")
    if len(log) < 10:
        raise InputError(src.path, None, None, f"only {len(log)} IMU samples")
    if src.unit_check:
        info["imu_units_check"] = check_imu_units(log, src)     # a unit mistake is an InputError
    else:
        info["imu_units_check"] = {"skipped": "[imu] unit_check = false"}
    declared = getattr(src.layout, "rate_hz", None) if src.layout is not None else None
    if declared:
        med = float(np.median(np.diff(log.t)))
        if med > 0 and abs(med * float(declared) - 1.0) > 0.2:
            # a data remark of the summary (a 'warning:' line), not a stderr line: a run that
            # then fails must still print one error line only
            info["note_rate_hz"] = (f"{os.path.basename(str(src.path))}: imu.layout.rate_hz = {float(declared):g} Hz, "
                                    f"but the median sample interval is {med:.6g} s ({1.0 / med:.4g} Hz): samples "
                                    f"are flagged as gaps against the declared rate; declare the log's own rate "
                                    f"(or leave it out)")
    scale = src.layout.time_scale if src.layout is not None else "gps_sow"
    t = log.t
    if scale in ("gps_week_sow", "gpst_unix", "utc_unix", "tag"):
        if week0 is None:
            raise InputError(src.path, None, "imu.layout.time_scale", f"time scale {scale!r} needs the GNSS week")
        if scale == "gpst_unix":
            t = t - GPST_UNIX_OFFSET
        elif scale == "utc_unix":
            import datetime as _dt

            from ..time import leap_seconds
            if leap_s is None:
                leap_s = leap_seconds(_dt.datetime(1970, 1, 1) + _dt.timedelta(seconds=float(t[0])))
                info["leap_seconds_source"] = "built-in table"
            else:
                info["leap_seconds_source"] = "navigation header"
            info["leap_seconds"] = int(leap_s)
            t = t - GPST_UNIX_OFFSET + leap_s
        elif scale == "tag":
            lay = src.layout
            _require_file(src.tag, "imu.tag")
            if not isinstance(lay.time, int):
                raise InputError(src.path, None, "imu.layout.time", "time_scale 'tag' needs the tick column by index")
            from ..io.imu_readers import TIME_UNITS
            fit, tinfo = stamp_stream_lines(src.path, src.tag, lay.time, TIME_UNITS[lay.time_unit],
                                            lay.delimiter)
            info["tag_fit"] = fit.as_dict()
            info["tag"] = tinfo
            t = fit(t)
        t = t - week0 * 604800.0
    if src.time_offset:
        t = t + src.time_offset
    log = dataclasses.replace(log, t=t, time_scale="gps_sow")
    if any(src.mount_rpy):
        from ..attitude import dcm_nb_from_euler
        C = dcm_nb_from_euler(*src.mount_rpy)
        if src.mount_inverse:
            C = C.T
        log = dataclasses.replace(log, dtheta_b=np.ascontiguousarray(log.dtheta_b @ C.T),
                                  dv_b=np.ascontiguousarray(log.dv_b @ C.T))
        info["mount_dcm"] = C.tolist()
    return log


def load_gnss(src: GnssSource) -> GnssData:
    """GNSS measurements of ``src``: PSINS ``obss``/``ephs`` (GPS), or -- RINEX 2/3 and u-blox
    logs -- the signal-aware reader :func:`deepnav.process.gnss_input.read_signal_obs`
    (systems of ``[gnss] systems``, one signal or an ionosphere-free pair per cell)."""
    sig = None
    if src.format in ("ubx", "rinex"):
        if src.format == "rinex":
            _require_file(src.obs, "gnss.obs")
            _require_file(src.nav, "gnss.nav")
        sig = read_signal_obs(src)
    if sig is not None:
        week0, sow, sats, code, nav, pvt, rinfo = sig
        g = GnssData(week0, sow, sats, code.pr, code.prr, nav, src.path or src.obs, code, pvt, rinfo)
    elif src.format == "psins_mat":
        from ..io.psins import read_psins_tc_mat
        _require_file(src.path, "gnss.path")
        d = read_psins_tc_mat(src.path)
        nav = nav_from_psins_eph(d.eph, os.path.basename(src.path))
        week0 = int(np.median(d.eph["week"])) if len(d.eph["week"]) else 0
        o = d.obs
        sow_u, inv = np.unique(o.sow, return_inverse=True)
        sats = tuple(sorted({f"G{int(p):02d}" for p in o.prn}))
        col = {s: i for i, s in enumerate(sats)}
        j = np.array([col[f"G{int(p):02d}"] for p in o.prn], dtype=np.int64)
        pr = np.full((sow_u.size, len(sats)), np.nan)
        prr = np.full_like(pr, np.nan)
        pr[inv, j] = o.pseudorange_m
        prr[inv, j] = o.pseudorange_rate_m_s
        g = GnssData(week0, sow_u, sats, pr, prr, nav, src.path)
    else:
        raise InputError("<config>", None, "gnss.format", f"unknown GNSS format {src.format!r}")
    if src.exclude:
        m = np.array([s not in src.exclude for s in g.sats], bool)
        ch = {}
        if g.code is not None:
            ch["code"] = take_code(g.code, cols=np.flatnonzero(m))
        g = dataclasses.replace(g, sats=tuple(np.array(g.sats)[m]), pr=g.pr[:, m], prr=g.prr[:, m], **ch)
    return g


def align_epochs(t_imu, sow, T: float):
    """Nearest IMU sample of each GNSS epoch. ``t_imu (N,)`` end times of the samples,
    ``sow (E,)`` epoch tags (same time scale). Returns ``(i (E,) int`` 0-based sample,
    ``dt (E,)`` = sow - t_imu[i] s, ``ok (E,)`` |dt| <= T, with a relative tolerance of
    1e-6 so that an epoch whose own sample was lost, exactly T from both neighbours,
    is kept despite the rounding of the stamps)."""
    t_imu = np.asarray(t_imu, float)
    sow = np.asarray(sow, float)
    j = np.clip(np.searchsorted(t_imu, sow), 1, len(t_imu) - 1)
    left = t_imu[j - 1]
    right = t_imu[j]
    i = np.where(np.abs(sow - left) <= np.abs(right - sow), j - 1, j)
    dt = sow - t_imu[i]
    return i.astype(np.int64), dt, np.abs(dt) <= T * (1.0 + 1e-6)



# ---------------------------------------------------------------------------- external fixes
@dataclass(frozen=True, eq=False)
class FixSolution:
    """Position/velocity fixes of an external solution (RTKLIB ``.pos``) in the shape
    of :class:`~deepnav.gnss.spp.SppSolution` that initialisation, statistics and the
    figures read: per epoch ``sow``, ``r_e`` (E,3) antenna ECEF m, ``v_e`` (E,3) m/s
    (NaN: none), ``q`` (E,) RTKLIB quality flag, ``sigma`` (E,6) ECEF per-axis 1-sigma
    of [r, v] after the Q scaling and floors (0: not used), ``sig_h``, ``sig_u``
    (E,) the horizontal (per axis) and vertical position sigmas, ``n_used`` (E,)
    satellites; ``valid`` (E,) a usable fix. DOPs are NaN (not in the file)."""

    week0: int
    sow: np.ndarray
    r_e: np.ndarray
    v_e: np.ndarray
    q: np.ndarray
    sigma: np.ndarray
    sig_h: np.ndarray
    sig_u: np.ndarray
    n_used: np.ndarray
    valid: np.ndarray
    source: str = ""

    def take(self, rows) -> "FixSolution":
        return FixSolution(self.week0, self.sow[rows], self.r_e[rows], self.v_e[rows], self.q[rows],
                           self.sigma[rows], self.sig_h[rows], self.sig_u[rows], self.n_used[rows],
                           self.valid[rows], self.source)

    @property
    def clk_m(self):
        return np.full(self.sow.shape, np.nan)

    @property
    def hdop(self):
        return np.full(self.sow.shape, np.nan)

    pdop = vdop = hdop


def load_pos_fixes(src: GnssSource) -> FixSolution:
    """Read ``src.path`` (RTKLIB ``.pos``) into a :class:`FixSolution` with the sigma
    model of :class:`GnssSource` (Q scaling, floors, ``max_pos_sigma``, ``use_vel``).
    ENU sigmas -> ECEF: ``diag(C diag(s_e^2, s_n^2, s_u^2) C^T)`` per epoch (cross terms
    of the file dropped: RTKLIB writes them signed-sqrt, and the loose update takes
    uncorrelated components)."""
    from ..io.reference import read_rtklib_pos
    _require_file(src.path, "gnss.path")
    ref = read_rtklib_pos(src.path)
    ex = ref.extra
    n = len(ref)
    for k in ("Q", "sdn", "sde", "sdu"):
        if k not in ex:
            raise InputError(src.path, None, k, "column needed for the loose input (sigmas and the Q flag)")
    q = ex["Q"].astype(int)
    qs = np.where(q == 1, src.q_scale[0], np.where(q == 2, src.q_scale[1], src.q_scale[2]))
    sp = np.column_stack([ex["sde"], ex["sdn"], ex["sdu"]])
    sp = np.maximum(np.abs(sp), src.pos_sigma_min) * qs[:, None]
    C = _enu_of(ref.r_e)                                    # ENU -> ECEF, (E,3,3)
    var_p = np.einsum("kij,kj->ki", C ** 2, sp ** 2)
    v_e = np.einsum("kij,kj->ki", C, np.column_stack([ref.v_n[:, 1], ref.v_n[:, 0], -ref.v_n[:, 2]]))
    if src.vel_lag:
        v_e = np.stack([np.interp(ref.t + src.vel_lag, ref.t, v_e[:, i], left=np.nan, right=np.nan)
                        for i in range(3)], 1)
    if all(k in ex for k in ("sdvn", "sdve", "sdvu")) and src.use_vel:
        sv = np.maximum(np.abs(np.column_stack([ex["sdve"], ex["sdvn"], ex["sdvu"]])), src.vel_sigma_min) * qs[:, None]
        var_v = np.einsum("kij,kj->ki", C ** 2, sv ** 2)
    else:
        var_v = np.zeros((n, 3))
    sig = np.sqrt(np.concatenate([var_p, var_v], 1))
    okv = np.all(np.isfinite(v_e), 1)
    sig[~okv, 3:] = 0.0
    if not src.use_vel:
        sig[:, 3:] = 0.0
    valid = np.all(np.isfinite(ref.r_e), 1) & (np.linalg.norm(sp, axis=1) <= src.max_pos_sigma)
    sig[~valid] = 0.0
    ns = ex.get("ns", np.full(n, np.nan))
    return FixSolution(int(ref.week0), ref.t.copy(), ref.r_e.copy(), v_e, q, sig,
                       np.hypot(sp[:, 0], sp[:, 1]) / np.sqrt(2), sp[:, 2], ns, valid, src.path)
