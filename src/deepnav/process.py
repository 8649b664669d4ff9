"""Real-data INS/GNSS post-processing: recorded IMU log + raw GNSS -> tight (or loose) ECEF filter.

Pipeline (:func:`process`), top to bottom::

    config   = load_process_config(path)                 TOML, human units -> SI (frozen)
    imu      = IMU log (PSINS .mat / .imu, or CSV with an ImuLayout), body axes FRD
    gnss     = dense (E, S) pseudoranges/rates + broadcast ephemeris (RINEX or PSINS .mat)
    spp      = single-point solution (every epoch, all satellites): init + comparison
    align    = each GNSS epoch -> nearest IMU sample (GPS time), measurement shifted to it
    init     = static (tilt from the accelerometers, gyro bias from the mean rate, heading
               from the GNSS course once moving) or moving start (course + SPP velocity)
    forward  = closed-loop ECEF error-state EKF with lever arm, recording (estimation.smoother)
    smooth   = closed-loop RTS smoother (optional)
    report   = SPP agreement, innovation statistics, bias convergence, continuity

Frames and signs: navigation frame ECEF (``e``), Earth-relative velocity; body axes
forward-right-down; NED attitude in the outputs; error states as in
:mod:`deepnav.estimation.layout` (``dr = r_hat - r``, ``C_hat = (I - [phi x]) C``,
instrument residual = true - estimated).

Time alignment. Everything runs on GPS time. IMU sample ``i`` (0-based) of the used
span ends at ``t_imu[i]`` (GPS seconds of week, after the configured ``time_offset``);
the run epoch (processing time 0) is ``t_imu[i0] - T`` (``T = 1 / rate``, the filter's
nominal interval; the actual sample times may jitter, e.g. PSINS's two late samples).
A GNSS epoch tagged ``s`` goes to the sample with the nearest ``t_imu``; engine index
``k = i - i0 + 1`` (the measurement applies at the end of interval k). The residual
offset ``dt = s - t_imu[i]`` (|dt| <= T/2 on a regular log) is removed by moving the
measurement to the IMU time to first order: ``PR(t_imu) = PR(s) - PRR dt``, tag
``s - dt`` (the rate itself is kept; its change over ``dt`` is < 1 mm/s). Epochs with
``|dt| > T`` (outside the IMU span or inside a gap) are dropped and counted. The
receiver clock offset of the tag itself (the tag is receiver time) is not corrected:
PR/PRR are consistent with the tag; a receiver clock error ``delta`` shifts the
geometry by ``range rate * delta`` (< 1 mm for ``delta`` < 1 us, receivers that steer
their clock to GPST; a free-running clock drifting to 1 ms would matter).

Lever arm ``l_b`` (body FRD, m, IMU -> antenna): modelled in the measurement geometry
with the current attitude estimate (``r_a = r + C_eb l_b``, ``v_a = v + C_eb (w_eb_b x
l_b)``, attitude columns in H; see :mod:`deepnav.estimation.smoother`). SPP fixes are
antenna positions; the IMU position is ``r_a - C_eb l_b`` at initialization and in the
comparison.

Initialization (``[init] mode``):

* ``static`` (or ``auto`` when the SPP speed stays below ``static_speed`` for at least
  ``min_static`` s at the start): roll and pitch by accelerometer levelling and the
  gyro bias as the mean rate minus the Earth rate over the static window
  (:func:`deepnav.ins.alignment.coarse_align_log`); with ``heading = "gyrocompass"``
  the coarse gyrocompass heading is used and refined by
  :func:`deepnav.ins.alignment.fine_align`; with ``heading = "gnss"`` (MEMS: a gyro bias
  of 6e-4 rad/s is 8 times the Earth rate, gyrocompassing is impossible) the
  attitude is propagated with the gyros (bias-compensated, NED strapdown) from the
  start to the first ``n_course`` epochs whose SPP horizontal speed exceeds
  ``min_speed``, the heading offset ``course(SPP velocity) - INS heading`` (circular
  mean) is applied back at the start as a rotation about the local down axis, and
  the filter runs from the first sample (so the static part feeds the bias
  estimates through the zero Doppler velocity). Assumes no sideslip and the IMU
  forward axis along the vehicle's (the initial heading sigma covers it).
  Position: mean SPP fix over the static window; velocity 0.
* ``moving``: the filter starts at the first epoch faster than ``min_speed``: position
  and velocity from SPP, heading = course, roll = pitch = 0 (sigma ``att_sigma``).

The clock starts from the median of ``PR_c - |s - r|`` (and the rate analogue) of the
first epoch, as a receiver would; without Doppler the drift comes from the first two
single-point clock biases; the bias is carried back to processing time 0 with that
drift (a free-running receiver clock drifts by hundreds of m/s). A satellite without a
rate keeps its pseudorange (the rate row is disabled by a zero sigma).

Reduced-satellite runs (``[gnss] reduce_to``): the satellites kept are the
``reduce_to`` highest (SPP elevation) at the first epoch at or after ``reduce_from`` s
from the IMU start, fixed from then on; the SPP used for initialization and for the
comparison always uses every satellite.
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .constants import C_LIGHT, DEG, DEG_PER_H, MG, OMEGA_E
from .io.errors import InputError

__all__ = ["ImuSource", "GnssSource", "InitConfig", "FilterSettings", "ProcessConfig",
           "load_process_config", "GnssData", "load_imu", "load_gnss", "align_epochs",
           "ProcessResult", "process", "compute_stats", "write_outputs", "summary_text",
           "spp_comparison_table", "nav_from_psins_eph"]


# ============================================================================ config
@dataclass(frozen=True)
class ImuSource:
    """``format``: 'psins_mat', 'psins_imu' or 'csv'; ``path``; ``layout`` (csv only, an
    :class:`~deepnav.io.imu_readers.ImuLayout`); ``on_bad`` 'error' | 'bridge';
    ``time_offset`` s added to the IMU stamps to get GPS seconds of week;
    ``week`` GPS week of the stamps (0: take the GNSS week).
    Error model (1-sigma, SI): ``gyro_bias`` rad/s, ``accel_bias`` m/s^2, ``gyro_sf``,
    ``accel_sf``, ``gyro_mis``, ``accel_mis`` rad, ``accel_k2`` 1/(m/s^2), ``arw``
    rad/sqrt(s), ``vrw`` m/s/sqrt(s), ``gyro_bi``, ``accel_bi`` bias instability (GM
    sigma), ``bi_tau`` s."""

    format: str
    path: str
    layout: object = None
    on_bad: str = "bridge"
    time_offset: float = 0.0
    week: int = 0
    gyro_bias: float = 6e-4
    accel_bias: float = 0.03
    gyro_sf: float = 1e-3
    accel_sf: float = 1e-3
    gyro_mis: float = 1e-3
    accel_mis: float = 1e-3
    accel_k2: float = 1e-5
    arw: float = 0.3 * DEG / 60.0           # 0.3 deg/sqrt(h)
    vrw: float = 0.1 / 60.0                 # 0.1 m/s/sqrt(h)
    gyro_bi: float = 10 * DEG_PER_H
    accel_bi: float = 0.1 * MG
    bi_tau: float = 300.0

    def spec(self, rate_hz: float):
        """The filter's :class:`~deepnav.imu.grades.ImuSpec` (3-sigma fields)."""
        from .imu.grades import ImuSpec
        return ImuSpec(accel_bias=3 * self.accel_bias, accel_sf=3 * self.accel_sf,
                       accel_misalign=3 * self.accel_mis, accel_k2=3 * self.accel_k2,
                       gyro_drift=3 * self.gyro_bias, gyro_sf=3 * self.gyro_sf,
                       gyro_misalign=3 * self.gyro_mis, arw=self.arw, vrw=self.vrw,
                       gyro_bi_sigma=self.gyro_bi, gyro_bi_tau=self.bi_tau,
                       accel_bi_sigma=self.accel_bi, accel_bi_tau=self.bi_tau, rate_hz=rate_hz)


@dataclass(frozen=True)
class GnssSource:
    """``format`` 'psins_mat' (obss/ephs of the same file as the IMU, or ``path``) or
    'rinex' (``obs``, ``nav`` paths). Measurement noise (1-sigma):
    ``sigma_pr^2 = pr_sigma^2 + (pr_sigma_el / sin el)^2`` (m), same for the rate
    (m/s). ``el_mask`` rad; ``iono``/``tropo`` model corrections (Klobuchar needs the
    navigation header); ``exclude`` satellite ids; ``reduce_to`` > 0 keeps only that
    many satellites (the highest at ``reduce_from`` s after the IMU start, then fixed)
    from ``reduce_from`` on (filter only; SPP always uses all)."""

    format: str = "psins_mat"
    path: str = ""
    obs: str = ""
    nav: str = ""
    pr_sigma: float = 3.0
    pr_sigma_el: float = 0.0
    prr_sigma: float = 0.1
    prr_sigma_el: float = 0.0
    el_mask: float = 10.0 * DEG
    iono: bool = True
    tropo: bool = True
    use_pr: bool = True
    use_prr: bool = True
    exclude: tuple = ()
    reduce_to: int = 0
    reduce_from: float = 0.0


@dataclass(frozen=True)
class InitConfig:
    """Initialization (module doc). Angles rad, speeds m/s, times s."""

    mode: str = "auto"              # auto | static | moving
    heading: str = "gnss"           # gnss | gyrocompass
    static_speed: float = 0.3
    min_static: float = 10.0
    min_speed: float = 2.0
    n_course: int = 5
    pos_sigma: float = 5.0
    vel_sigma: float = 0.2
    att_sigma: tuple = (1.0 * DEG, 1.0 * DEG, 5.0 * DEG)
    clk_sigma: tuple = (10.0, 1.0)
    static_bias_prior: bool = True  # static start: gyro-bias prior sigma from the static mean


@dataclass(frozen=True)
class FilterSettings:
    coupling: str = "tight"         # tight | loose
    layout: str = "bias17"
    gate: float = 25.0
    cov_rate: float = 50.0          # Hz
    clk_h0: float = 2e-19
    clk_hm2: float = 2e-20
    instrument_rw: float = 0.0
    smoother: bool = True
    lever_arm: tuple = (0.0, 0.0, 0.0)   # m, body FRD, IMU -> antenna


@dataclass(frozen=True)
class ProcessConfig:
    imu: ImuSource
    gnss: GnssSource
    init: InitConfig = field(default_factory=InitConfig)
    filter: FilterSettings = field(default_factory=FilterSettings)
    reference: str = ""             # optional RTKLIB .pos reference trajectory
    plots: bool = True
    name: str = "process"
    source: str = "<config>"


# key -> (dimension, default unit) for quantities; ("bool",) ("int",) ("str",) ("strlist",)
_SPEC = {
    "run": {"name": ("str",), "plots": ("bool",), "reference": ("path",)},
    "imu": {"format": ("str",), "path": ("path",), "on_bad": ("str",), "time_offset": ("time", "s"),
            "week": ("int",), "gyro_bias": ("angular_rate", "rad/s"), "accel_bias": ("acceleration", "m/s^2"),
            "gyro_sf": ("ratio", ""), "accel_sf": ("ratio", ""), "gyro_mis": ("angle", "rad"),
            "accel_mis": ("angle", "rad"), "accel_k2": ("inverse_acceleration", "1/(m/s^2)"),
            "arw": ("angle_random_walk", "deg/sqrt(h)"), "vrw": ("velocity_random_walk", "m/s/sqrt(h)"),
            "gyro_bi": ("angular_rate", "deg/h"), "accel_bi": ("acceleration", "mg"), "bi_tau": ("time", "s")},
    "imu.layout": {"kind": ("str",), "gyro_unit": ("str",), "accel_unit": ("str",), "time": ("col",),
                   "gx": ("col",), "gy": ("col",), "gz": ("col",), "ax": ("col",), "ay": ("col",),
                   "az": ("col",), "delimiter": ("str",), "header_rows": ("int",), "comment": ("str",),
                   "time_unit": ("str",), "time_scale": ("str",), "axes": ("strlist",),
                   "gyro_saturation": ("float",), "accel_saturation": ("float",), "rate_hz": ("frequency", "Hz")},
    "gnss": {"format": ("str",), "path": ("path",), "obs": ("path",), "nav": ("path",),
             "pr_sigma": ("length", "m"), "pr_sigma_el": ("length", "m"), "prr_sigma": ("speed", "m/s"),
             "prr_sigma_el": ("speed", "m/s"), "el_mask": ("angle", "deg"), "iono": ("bool",),
             "tropo": ("bool",), "use_pr": ("bool",), "use_prr": ("bool",), "exclude": ("strlist",),
             "reduce_to": ("int",), "reduce_from": ("time", "s")},
    "init": {"mode": ("str",), "heading": ("str",), "static_speed": ("speed", "m/s"),
             "min_static": ("time", "s"), "min_speed": ("speed", "m/s"), "n_course": ("int",),
             "pos_sigma": ("length", "m"), "vel_sigma": ("speed", "m/s"), "att_sigma": ("angle", "deg", 3),
             "clk_sigma": ("float", None, 2), "static_bias_prior": ("bool",)},
    "filter": {"coupling": ("str",), "layout": ("str",), "gate": ("float",), "cov_rate": ("frequency", "Hz"),
               "clk_h0": ("float",), "clk_hm2": ("float",), "instrument_rw": ("float",), "smoother": ("bool",),
               "lever_arm": ("length", "m", 3)},
}
_CHOICES = {("imu", "format"): ("psins_mat", "psins_imu", "csv"), ("imu", "on_bad"): ("error", "bridge"),
            ("gnss", "format"): ("psins_mat", "rinex"), ("init", "mode"): ("auto", "static", "moving"),
            ("init", "heading"): ("gnss", "gyrocompass"), ("filter", "coupling"): ("tight", "loose"),
            ("filter", "layout"): ("bias17", "paper38", "nav9")}


def _tname(v):
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list",
            dict: "a table"}.get(type(v), type(v).__name__)


def _convert(fname, base: Path, sec, key, value, spec):
    from .scenarios.units import UnitError, parse_quantity
    where = f"[{sec}] {key}"
    kind = spec[0]

    def bad(reason):
        return InputError(fname, None, f"{sec}.{key}", reason)

    if len(spec) == 3:          # fixed-length list
        n = spec[2]
        if not isinstance(value, list) or len(value) != n:
            raise bad(f"expected a list of {n} values, got {_tname(value)}"
                      + (f" of length {len(value)}" if isinstance(value, list) else ""))
        return tuple(_convert(fname, base, sec, f"{key}[{i}]", v, spec[:2]) for i, v in enumerate(value))
    if kind == "str":
        if not isinstance(value, str):
            raise bad(f"expected a string, got {_tname(value)}")
        ch = _CHOICES.get((sec, key))
        if ch and value not in ch:
            raise bad(f"expected one of {', '.join(ch)}, got {value!r}")
        return value
    if kind == "path":
        if not isinstance(value, str):
            raise bad(f"expected a path string, got {_tname(value)}")
        if not value:
            return ""
        p = Path(value).expanduser()
        return str(p if p.is_absolute() else (base / p))
    if kind == "col":
        if isinstance(value, bool) or not isinstance(value, (str, int)):
            raise bad(f"expected a column name or index, got {_tname(value)}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise bad(f"expected true or false, got {_tname(value)}")
        return value
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad(f"expected an integer, got {_tname(value)}")
        return int(value)
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad(f"expected a number, got {_tname(value)}")
        return float(value)
    if kind == "strlist":
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise bad(f"expected a list of strings, got {_tname(value)}")
        return tuple(value)
    try:
        return parse_quantity(value, kind, spec[1], where)
    except UnitError as e:
        raise bad(str(e).split(": ", 1)[-1]) from None


def _section(fname, base, doc, sec, skip=()):
    tab = doc
    for part in sec.split("."):
        tab = tab.get(part, {})
        if not isinstance(tab, dict):
            raise InputError(fname, None, sec, f"expected a table, got {_tname(tab)}")
    spec = _SPEC[sec]
    out = {}
    for k, v in tab.items():
        if k in skip:
            continue
        if k not in spec:
            raise InputError(fname, None, f"{sec}.{k}", f"unknown key (allowed: {', '.join(sorted(spec))})")
        out[k] = _convert(fname, base, sec, k, v, spec[k])
    return out


def load_process_config(path) -> ProcessConfig:
    """Read a processing config (TOML). Sections ``[run] [imu] [imu.layout] [gnss] [init]
    [filter]``; quantities are numbers in the key's default unit or ``"<number> <unit>"``
    strings; relative paths are relative to the config file. Raises :class:`InputError`
    naming the file and ``section.key`` for an unknown key, a wrong type or unit, and
    the line for a TOML syntax error."""
    from .io.imu_readers import ImuLayout
    path = Path(path)
    fname = path.name
    if not path.is_file():
        raise InputError(fname, None, None, "config file not found")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as e:
        msg = str(e)
        import re
        m = re.search(r"line (\d+)", msg)
        raise InputError(fname, int(m.group(1)) if m else None, None, f"TOML syntax error: {msg}") from None
    except UnicodeDecodeError:
        raise InputError(fname, None, None, "not a UTF-8 text file") from None
    base = path.resolve().parent
    for k in doc:
        if k not in ("run", "imu", "gnss", "init", "filter"):
            raise InputError(fname, None, k, "unknown section (allowed: run, imu, gnss, init, filter)")
    run = _section(fname, base, doc, "run")
    imu = _section(fname, base, doc, "imu", skip=("layout",))
    if "format" not in imu or "path" not in imu:
        raise InputError(fname, None, "imu.format" if "format" not in imu else "imu.path", "required key missing")
    lay = None
    if imu["format"] == "csv":
        lk = _section(fname, base, doc, "imu.layout")
        if "axes" in lk:
            lk["axes"] = tuple(lk["axes"])
        try:
            lay = ImuLayout(**lk)
        except InputError as e:
            raise InputError(fname, None, f"imu.layout.{e.field or ''}".rstrip("."), e.reason) from None
        except (TypeError, ValueError) as e:
            raise InputError(fname, None, "imu.layout", str(e)) from None
    elif "layout" in doc.get("imu", {}):
        raise InputError(fname, None, "imu.layout", "only allowed with format = 'csv'")
    gn = _section(fname, base, doc, "gnss")
    if gn.get("format", "psins_mat") == "rinex" and (not gn.get("obs") or not gn.get("nav")):
        raise InputError(fname, None, "gnss.obs" if not gn.get("obs") else "gnss.nav",
                         "required with format = 'rinex'")
    if gn.get("format", "psins_mat") == "psins_mat" and not gn.get("path"):
        if imu["format"] != "psins_mat":
            raise InputError(fname, None, "gnss.path", "required (the IMU is not a PSINS .mat file)")
        gn["path"] = imu["path"]
    init = _section(fname, base, doc, "init")
    filt = _section(fname, base, doc, "filter")
    for sec, d, keys in (("gnss", gn, ("pr_sigma", "prr_sigma")), ("filter", filt, ("cov_rate",)),
                         ("init", init, ("min_speed",))):
        for k in keys:
            if k in d and not d[k] > 0:
                raise InputError(fname, None, f"{sec}.{k}", "must be positive")
    return ProcessConfig(
        imu=ImuSource(layout=lay, **imu), gnss=GnssSource(**gn), init=InitConfig(**init),
        filter=FilterSettings(**filt), reference=run.get("reference", ""), plots=run.get("plots", True),
        name=run.get("name", path.stem), source=str(path))


# ============================================================================ inputs
@dataclass(frozen=True)
class GnssData:
    """Dense GNSS measurements: ``week0``; ``sow (E,)`` receiver tags (s of week0);
    ``sats (S,)``; ``pr (E,S)`` m, ``prr (E,S)`` m/s (NaN absent); ``nav`` broadcast source."""

    week0: int
    sow: np.ndarray
    sats: tuple
    pr: np.ndarray
    prr: np.ndarray
    nav: object
    source: str = ""


def nav_from_psins_eph(eph: dict, source: str = "psins"):
    """:class:`~deepnav.gnss.ephemeris.NavigationData` from PSINS ``ephs`` columns
    (:data:`deepnav.io.psins.EPHS_COLUMNS`, GPS LNAV). A zero fit interval means the
    standard 4 h."""
    from .gnss.ephemeris import NavigationData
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
    return NavigationData.from_records(recs, source=source)


def _require_file(path, what):
    if not path:
        raise InputError("<config>", None, what, "no file given")
    if not os.path.isfile(path):
        raise InputError(path, None, None, "file not found")


def load_imu(src: ImuSource):
    """The IMU log (:class:`~deepnav.io.imu_readers.ImuLog`, body FRD, t in GPS sow)."""
    from .io.imu_readers import read_imu_csv
    from .io.psins import read_psins_imu, read_psins_tc_mat
    _require_file(src.path, "imu.path")
    if src.format == "psins_mat":
        log = read_psins_tc_mat(src.path, on_bad=src.on_bad).imu
    elif src.format == "psins_imu":
        log = read_psins_imu(src.path, on_bad=src.on_bad)[0]
    else:
        log = read_imu_csv(src.path, src.layout, on_bad=src.on_bad, body="frd")
    if len(log) < 10:
        raise InputError(src.path, None, None, f"only {len(log)} IMU samples")
    if src.time_offset:
        log = dataclasses.replace(log, t=log.t + src.time_offset)
    return log


def load_gnss(src: GnssSource) -> GnssData:
    from .constants import F_L1
    if src.format == "psins_mat":
        from .io.psins import read_psins_tc_mat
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
        from .gnss.rinex_nav import read_rinex_nav
        from .gnss.rinex_obs import read_rinex_obs
        from .constants import SECONDS_PER_WEEK
        _require_file(src.obs, "gnss.obs")
        _require_file(src.nav, "gnss.nav")
        obs = read_rinex_obs(src.obs)
        nav = read_rinex_nav(src.nav)
        if not obs.n_epochs:
            raise InputError(src.obs, None, None, "no observation epoch")
        week0 = int(obs.week[0])
        sow = (obs.week - week0) * float(SECONDS_PER_WEEK) + obs.sow
        pr = obs.pseudorange_l1()
        dop = obs.doppler_l1()
        prr = -C_LIGHT / F_L1 * dop
        keep = np.array([s.startswith("G") for s in obs.sats])
        g = GnssData(week0, np.asarray(sow, float), tuple(np.array(obs.sats)[keep]), pr[:, keep],
                     prr[:, keep], nav, src.obs)
    if src.exclude:
        m = np.array([s not in src.exclude for s in g.sats], bool)
        g = dataclasses.replace(g, sats=tuple(np.array(g.sats)[m]), pr=g.pr[:, m], prr=g.prr[:, m])
    return g


def align_epochs(t_imu, sow, T: float):
    """Nearest IMU sample of each GNSS epoch. ``t_imu (N,)`` end times of the samples,
    ``sow (E,)`` epoch tags (same time scale). Returns ``(i (E,) int`` 0-based sample,
    ``dt (E,)`` = sow - t_imu[i] s, ``ok (E,)`` |dt| <= T)."""
    t_imu = np.asarray(t_imu, float)
    sow = np.asarray(sow, float)
    j = np.clip(np.searchsorted(t_imu, sow), 1, len(t_imu) - 1)
    left = t_imu[j - 1]
    right = t_imu[j]
    i = np.where(np.abs(sow - left) <= np.abs(right - sow), j - 1, j)
    dt = sow - t_imu[i]
    return i.astype(np.int64), dt, np.abs(dt) <= T


# ============================================================================ processing
@dataclass(frozen=True)
class ProcessResult:
    config: ProcessConfig
    T: float
    sow0: float                 # GPS sow of processing time 0 (run epoch)
    week0: int
    i0: int                     # first IMU sample used (0-based)
    forward: object             # estimation.smoother.RecordedPass
    smoothed: object | None     # estimation.smoother.SmoothedResult or None
    spp: object                 # gnss.spp.SppSolution (all satellites, every epoch)
    spp_k: np.ndarray           # (E,) engine index of each SPP epoch (< 1: before the filter start)
    sats: tuple
    init_info: dict
    stats: dict
    reference: object | None = None


def _enu_of(r_e):
    from .earth import dcm_en_enu, ecef_to_geodetic
    lat, lon, h = ecef_to_geodetic(np.asarray(r_e, float))
    return dcm_en_enu(lat, lon)


def _course(v_e, r_e):
    C = _enu_of(r_e)                                   # ENU -> ECEF
    enu = np.einsum("...ji,...j->...i", C, v_e)
    return np.arctan2(enu[..., 0], enu[..., 1]), np.hypot(enu[..., 0], enu[..., 1])


def _sigmas(base, el_term, el):
    s2 = base ** 2 + np.where(np.isfinite(el), (el_term / np.maximum(np.sin(el), 0.05)) ** 2, el_term ** 2 * 4)
    return np.sqrt(s2)


def _initialize(cfg: ProcessConfig, log, T, spp, spp_i, spp_ok, lever):
    """Returns (i0, C_nb_e, v_e, r_e, p (27,), info)."""
    from .attitude import dcm_nb_from_euler, euler_from_dcm_nb
    from .earth import dcm_en_ned, ecef_to_geodetic
    from .ins.alignment import FineAlignmentConfig, coarse_align_log, fine_align, strapdown_ned
    ic = cfg.init
    valid = spp.valid & spp_ok & np.all(np.isfinite(spp.r_e), 1)
    if not valid.any():
        raise ValueError("no single-point GNSS fix inside the IMU span: cannot initialize")
    has_v = valid & np.all(np.isfinite(spp.v_e), 1)
    course, speed = _course(np.where(has_v[:, None], spp.v_e, 0.0), np.where(valid[:, None], spp.r_e, 1e7))
    speed = np.where(has_v, speed, np.nan)
    ev = np.flatnonzero(valid)
    fast = ev[speed[ev] > ic.min_speed]
    if not has_v.any() and ic.mode != "static":
        raise ValueError("no GNSS velocity (Doppler) to detect a static start or to give a heading: "
                         "set init.mode = 'static' and init.heading = 'gyrocompass'")

    def need_course():
        if fast.size == 0:
            raise ValueError(f"the vehicle never exceeds init.min_speed = {ic.min_speed} m/s: no GNSS heading "
                             f"(a static data set needs init.heading = 'gyrocompass')")
    info = {}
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
        else:
            need_course()
            roll, pitch, _ = euler_from_dcm_nb(C_nb)
            yaw = 0.0
            first = fast[: ic.n_course]
            for _it in range(2):
                C0 = dcm_nb_from_euler(roll, pitch, yaw)
                # gyro bias = static mean rate - Earth rate in body axes (heading-dependent part
                # iterated with the heading)
                bg = ca.w_b - C0.T @ w_ie_n
                offs = []
                C = C0
                prev = None
                i_prev = 0
                for e in first:
                    i_e = int(spp_i[e]) + 1
                    C, _, _, prev, _ = strapdown_ned(C, np.zeros(3), lat, lon, h, log.dtheta_b[i_prev:i_e],
                                                     log.dv_b[i_prev:i_e], log.dt[i_prev:i_e], gyro_bias=bg,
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
        t_s = max(i_end * T, T)
        s_h = OMEGA_E * math.cos(lat) * ic.att_sigma[2]
        sg = np.sqrt(cfg.imu.arw ** 2 / t_s + np.array([s_h, s_h, 0.0]) ** 2)
        info["gyro_bias_static_sigma_rad_s"] = sg.tolist()
        info["_gyro_sigma"] = sg
        i0 = 0
        C_en = dcm_en_ned(lat, lon)
        C_eb = C_en @ C_nb
        r_imu = r_ant - C_eb @ lever
        v_e = np.zeros(3)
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


def process(cfg: ProcessConfig, log=None, gnss: GnssData | None = None) -> ProcessResult:
    """Run the whole chain (module doc) without writing anything."""
    from .estimation.engine import FilterConfig, LooseEpochs, NavInit, initial_covariance
    from .estimation.layout import StateLayout
    from .estimation.smoother import rts_smooth, run_recording_filter
    from .gnss.preprocess import prepare_tight
    from .gnss.spp import SppConfig, solve_spp
    from .time import GpsTime

    log = load_imu(cfg.imu) if log is None else log
    gnss = load_gnss(cfg.gnss) if gnss is None else gnss
    T = 1.0 / float(log.rate_hz)
    lever = np.asarray(cfg.filter.lever_arm, float)
    klob = getattr(gnss.nav, "klobuchar", None)
    spp_cfg = SppConfig(el_mask=cfg.gnss.el_mask, iono=cfg.gnss.iono and klob is not None, tropo=cfg.gnss.tropo,
                        prr_sigma_m_s=cfg.gnss.prr_sigma)
    if cfg.imu.week and cfg.imu.week != gnss.week0:
        raise InputError(cfg.imu.path, None, "imu.week", f"week {cfg.imu.week} differs from the GNSS week {gnss.week0}")
    # --- time alignment (GPS sow of week0)
    i_all, dt_all, ok_all = align_epochs(log.t, gnss.sow, T)
    inside = ok_all & (gnss.sow >= log.t[0] - T) & (gnss.sow <= log.t[-1] + T / 2)
    if inside.sum() < 2:
        raise ValueError(f"fewer than 2 GNSS epochs inside the IMU span ({log.t[0]:.3f} .. {log.t[-1]:.3f} s of "
                         f"week {gnss.week0}; GNSS {gnss.sow[0]:.3f} .. {gnss.sow[-1]:.3f})")
    ge = np.flatnonzero(inside)
    sow_e = gnss.sow[ge]
    pr_e = gnss.pr[ge] - np.where(np.isfinite(gnss.prr[ge]), gnss.prr[ge], 0.0) * dt_all[ge, None]
    prr_e = gnss.prr[ge]
    tag_e = sow_e - dt_all[ge]
    spp = solve_spp(gnss.week0, tag_e, gnss.sats, pr_e, gnss.nav, spp_cfg, prr=prr_e)
    spp_i = i_all[ge]
    i0, C_eb0, v0, r0, p0, info = _initialize(cfg, log, T, spp, spp_i, np.ones(ge.size, bool), lever)
    info["epochs_dropped_outside_imu"] = int((~inside).sum())
    info["max_abs_time_offset_s"] = float(np.max(np.abs(dt_all[ge])))
    info["rms_time_offset_s"] = float(np.sqrt(np.mean(dt_all[ge] ** 2)))
    # --- engine indices
    k = spp_i - i0 + 1
    use = k >= 1
    sow0 = float(log.t[i0] - T)
    t0 = GpsTime(gnss.week0, sow0)
    fl = StateLayout.preset(cfg.filter.layout)
    ic = cfg.init
    fcfg = FilterConfig(layout=fl, frame="e", closed_loop=True, use_pr=cfg.gnss.use_pr, use_prr=cfg.gnss.use_prr,
                        gate=cfg.filter.gate, cov_rate_hz=cfg.filter.cov_rate, pos_sigma=ic.pos_sigma,
                        vel_sigma=ic.vel_sigma, att_sigma=tuple(ic.att_sigma), clk_sigma=tuple(ic.clk_sigma),
                        instrument_rw=cfg.filter.instrument_rw, clk_h0=cfg.filter.clk_h0,
                        clk_hm2=cfg.filter.clk_hm2)
    spec = cfg.imu.spec(log.rate_hz)
    P0 = initial_covariance(fcfg, spec)
    sg = info.pop("_gyro_sigma", None)
    if sg is not None and "gyro_drift" in fl and ic.static_bias_prior:
        # the static mean measured the gyro bias: its prior sigma replaces the spec's
        i = fl.start("gyro_drift")
        for a in range(3):
            P0[i + a, i + a] = min(P0[i + a, i + a], max(sg[a], 1e-7) ** 2)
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
    ep = prepare_tight(gnss.week0, tag_e[use], k[use], gnss.sats, pr_e[use], np.where(no_rate, 0.0, prr_e[use]),
                       gnss.nav, t0, None, "e",
                       T, cfg.gnss.pr_sigma, cfg.gnss.prr_sigma, approx_r_e=r_apx,
                       iono=cfg.gnss.iono and klob is not None, tropo=cfg.gnss.tropo)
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
        o = ep.ok[e]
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
    init = NavInit(C_eb0, v0, r0, cdt, cddt, p0)
    dth = log.dtheta_b[i0:]
    dvb = log.dv_b[i0:]
    if cfg.filter.coupling == "tight":
        meas = ep
    else:
        sv = spp.valid[use] & np.all(np.isfinite(spp.v_e[use]), 1)
        cx = spp.cov_x[use]
        cv = spp.cov_v[use]
        scale_p = (cfg.gnss.pr_sigma / 0.5) ** 2          # SPP weights assume ~0.5 m UERE
        ps = np.sqrt(np.maximum(np.trace(cx[:, :3, :3], axis1=1, axis2=2) / 3 * scale_p, 1e-4))
        vs = np.sqrt(np.maximum(np.trace(cv[:, :3, :3], axis1=1, axis2=2) / 3, 1e-6))
        z = np.concatenate([spp.r_e[use], spp.v_e[use]], 1)
        sig = np.concatenate([np.repeat(ps[:, None], 3, 1), np.repeat(vs[:, None], 3, 1)], 1)
        meas = LooseEpochs(ep.idx[sv], np.ascontiguousarray(z[sv]), np.ascontiguousarray(np.nan_to_num(sig[sv])))
    rec = run_recording_filter(None, dth, dvb, T, init, fcfg, spec, meas, P0=P0, lever_b=lever)
    sm = rts_smooth(rec) if cfg.filter.smoother and rec.meas_idx.size > 1 else None
    ref = None
    if cfg.reference:
        from .io.reference import read_rtklib_pos
        _require_file(cfg.reference, "run.reference")
        ref = read_rtklib_pos(cfg.reference)
    res = ProcessResult(cfg, T, sow0, gnss.week0, i0, rec, sm, spp, k, gnss.sats, info, {}, ref)
    stats = compute_stats(res, use)
    return dataclasses.replace(res, stats=stats)


# ============================================================================ statistics
def _ant(res, C, r):
    lever = np.asarray(res.config.filter.lever_arm, float)
    return r + np.einsum("kij,j->ki", C, lever)


def compute_stats(res: ProcessResult, use) -> dict:
    """Numbers for the report (all SI unless the key says otherwise)."""
    rec = res.forward
    L = rec.layout
    T = res.T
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
    st["nis_mean_per_dof"] = float(np.sum(rec.nis) / max(1, np.sum(rec.nmeas)))
    st["epochs_with_update"] = int(np.sum(rec.nmeas > 0))
    st["scalars_per_epoch_min"] = int(np.min(rec.nmeas)) if rec.nmeas.size else 0
    # SPP agreement (antenna positions) at the epochs; posterior and prior
    spp = res.spp
    eu = np.flatnonzero(use)
    ok = spp.valid[eu] & np.all(np.isfinite(spp.r_e[eu]), 1)
    j = np.arange(eu.size)[ok]          # epoch rows of the forward record (same order)
    if j.size:
        r_post = _ant(res, rec.ep_C[j], rec.ep_r[j])
        r_prior = _ant(res, rec.ep_C[j], rec.ep_r[j] + rec.dx[j][:, L.pos])
        C = _enu_of(spp.r_e[eu][ok])
        uere = res.config.gnss.pr_sigma
        exp_h = spp.hdop[eu][ok] * uere / np.sqrt(2)
        exp_u = spp.vdop[eu][ok] * uere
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
        st["spp_pdop_median"] = float(np.median(spp.pdop[eu][ok]))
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
            tt = rec.meas_idx * T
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
    if res.reference is not None:
        st["reference"] = _reference_stats(res)
    return st


def _reference_stats(res):
    """Forward solution (IMU reference point) minus the reference trajectory, ENU, at the
    filter output times inside the reference span (reference positions linearly
    interpolated in ECEF; the reference is taken to describe the IMU point)."""
    ref = res.reference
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
    for k, lab in zip(("pr", "prr"), s.get("innovation_kinds", ("pr", "prr"))):
        d = s[f"innov_{k}"]
        L.append(f"  innovations {lab:3s}: n={d['n']} rejected={d['rejected']} normalized mean={d['mean']:+.3f} "
                 f"std={d['std']:.3f}")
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
    if "reference" in s:
        L.append(f"  reference: {s['reference']}")
    return "\n".join(L)


# ============================================================================ outputs
def write_outputs(res: ProcessResult, out, overwrite: bool = False) -> list[str]:
    """Write everything into ``out`` atomically (nothing there on failure). Files:
    ``solution.parquet`` (forward, :func:`deepnav.io.results.solution_table` columns plus
    ``gps_sow``), ``smoothed.parquet`` (same columns, at the GNSS epochs),
    ``innovations.parquet``, ``spp_comparison.parquet`` (per epoch: ``gps_sow``, SPP
    ``n_used``, DOPs, ``d_{e,n,u}_m`` = SPP minus filter antenna position (posterior, ENU),
    expected sigmas ``sig_h_m = HDOP pr_sigma / sqrt 2``, ``sig_u_m = VDOP pr_sigma``),
    ``summary.json``, ``config.toml`` (a copy) and PNG figures."""
    import pyarrow as pa
    from .io.atomic import atomic_output_dir, atomic_write_text
    from .io.results import innovations_table, solution_table, write_parquet
    rec = res.forward
    with atomic_output_dir(out, overwrite=overwrite) as tmp:
        tab = solution_table(rec)
        tab = tab.append_column("gps_sow", pa.array(res.sow0 + rec.t))
        write_parquet(tab, tmp / "solution.parquet")
        if res.smoothed is not None:
            ts = solution_table(res.smoothed)
            ts = ts.append_column("gps_sow", pa.array(res.sow0 + res.smoothed.t))
            write_parquet(ts, tmp / "smoothed.parquet")
        it = innovations_table(rec, res.T, () if res.config.filter.coupling == "loose" else res.sats)
        if res.config.filter.coupling == "loose":      # rows are ECEF x/y/z of position, velocity
            kind = np.where(np.asarray(it["kind"]) == "pr", "pos", "vel")
            it = it.set_column(it.column_names.index("kind"), "kind", pa.array(kind))
            axis = np.array(["x", "y", "z"])[[int(c[2:]) for c in np.asarray(it["sat"])]]
            it = it.set_column(it.column_names.index("sat"), "sat", pa.array(axis))
        it = it.append_column("gps_sow", pa.array(res.sow0 + np.asarray(it["t_s"])))
        write_parquet(it, tmp / "innovations.parquet")
        write_parquet(spp_comparison_table(res), tmp / "spp_comparison.parquet")
        atomic_write_text(tmp / "summary.json", json.dumps(res.stats, indent=2, default=float))
        if os.path.isfile(res.config.source):
            atomic_write_text(tmp / "config.toml", Path(res.config.source).read_text(encoding="utf-8"))
        if res.config.plots:
            from .plots.process import plot_all
            plot_all(res, tmp)
        names = sorted(p.name for p in tmp.iterdir())
    return names


def spp_comparison_table(res: ProcessResult):
    import pyarrow as pa
    rec = res.forward
    spp = res.spp
    sel = np.flatnonzero(res.spp_k >= 1)      # SPP rows of the filter epochs, same order
    r_post = _ant(res, rec.ep_C, rec.ep_r)
    rs = spp.r_e[sel]
    okr = np.all(np.isfinite(rs), 1)
    C = _enu_of(np.where(okr[:, None], rs, r_post))
    d = np.einsum("kji,kj->ki", C, rs - r_post)
    u = res.config.gnss.pr_sigma
    return pa.table({"t_s": rec.meas_idx * res.T, "gps_sow": res.sow0 + rec.meas_idx * res.T,
                     "n_used": spp.n_used[sel], "pdop": spp.pdop[sel], "hdop": spp.hdop[sel], "vdop": spp.vdop[sel],
                     "d_e_m": d[:, 0], "d_n_m": d[:, 1], "d_u_m": d[:, 2],
                     "sig_h_m": spp.hdop[sel] * u / math.sqrt(2), "sig_u_m": spp.vdop[sel] * u,
                     "filter_nmeas": rec.nmeas})
