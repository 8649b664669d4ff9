"""Processing configuration: TOML (human units) -> frozen dataclasses in SI.

The keys, their kinds, units, choices and ranges are rows of the key table
(:data:`deepnav.scenarios.keys.PROCESS_KEYS`); the dataclasses below hold the defaults the
rows restate (``tests/scenarios/test_schema.py`` checks they agree). A new key is a field
here and a row there. See the package doc of :mod:`deepnav.process` for the pipeline.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..constants import DEG, DEG_PER_H, MG
from ..io.errors import InputError
from ..scenarios.keys import keys, section_keys
from .ranges import check_ranges  # value ranges (sigmas > 0, counts >= 1, ...)

__all__ = ["ImuSource", "GnssSource", "InitConfig", "FilterSettings", "OutageConfig", "ProcessConfig",
           "load_process_config"]


@dataclass(frozen=True)
class ImuSource:
    """``format``: 'psins_mat', 'psins_imu' or 'csv'; ``path``; ``layout`` (csv only, an
    :class:`~deepnav.io.imu_readers.ImuLayout`); ``on_bad`` 'error' | 'bridge';
    ``time_offset`` s added to the IMU stamps to get GPS seconds of week (``"auto"`` in the
    file: ``time_offset_auto``, the estimate of :mod:`deepnav.process.time_offset` is used);
    ``week`` GPS week of the stamps (0: take the GNSS week); ``tag`` the RTKLIB
    ``.tag`` file of a CSV with ``[imu.layout] time_scale = 'tag'`` (default: the CSV
    path + '.tag'); ``mount_rpy`` (rad) roll, pitch, yaw of the IMU axes (after the
    layout's ``axes`` mapping) relative to the body axes (FRD), z-y-x Euler angles:
    ``v_body = C(roll, pitch, yaw) v_imu`` with ``C`` = :func:`deepnav.attitude.dcm_nb_from_euler`
    (the IMU frame is the body frame turned by yaw about z, then pitch about y, then
    roll about x); ``mount_inverse = true``: the angles describe the body axes relative to
    the IMU axes instead (``v_body = C^T v_imu``; the drive-0708 author's convention).
    ``unit_check`` (default true): the declared units are checked against physics before
    processing (:mod:`deepnav.process.imu_check`); false skips it (a turntable or a
    spinning rig, whose quietest windows still rotate fast).
    Error model (1-sigma, SI): ``gyro_bias`` rad/s, ``accel_bias`` m/s^2, ``gyro_sf``,
    ``accel_sf``, ``gyro_mis``, ``accel_mis`` rad, ``accel_k2`` 1/(m/s^2), ``arw``
    rad/sqrt(s), ``vrw`` m/s/sqrt(s), ``gyro_bi``, ``accel_bi`` bias instability (GM
    sigma), ``bi_tau`` s."""

    format: str
    path: str
    layout: object = None
    on_bad: str = "bridge"
    time_offset: float = 0.0
    time_offset_auto: bool = False
    week: int = 0
    tag: str = ""
    mount_rpy: tuple = (0.0, 0.0, 0.0)
    mount_inverse: bool = False
    unit_check: bool = True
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
        from ..imu.grades import ImuSpec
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
    from ``reduce_from`` on (filter only; SPP always uses all).

    ``format = 'pos'``: an RTKLIB ``.pos`` solution (``path``; RTK, PPP or SPP) is the
    position/velocity input of loose coupling (antenna, GPST). Sigma of each fix:
    the file's ``sdn sde sdu`` (m) and ``sdvn sdve sdvu`` (m/s), each floored at
    ``pos_sigma_min`` / ``vel_sigma_min``, times ``q_scale[0|1|2]`` for Q = 1 (fix), 2
    (float), anything else (single, DGPS, PPP: 5, 4, 6); fixes with a scaled 3-D
    position sigma above ``max_pos_sigma`` are skipped; ``use_vel = false`` uses the
    positions only; ``vel_lag`` (s): the file's velocities describe the instant
    ``vel_lag`` earlier than their tag (a filtered velocity that lags the positions): the
    velocity used at epoch ``t`` is the file's interpolated at ``t + vel_lag``. The ENU sigmas are carried into ECEF per axis (diagonal of
    ``C diag(s^2) C^T``; the engine's loose update takes uncorrelated components).

    ``format = 'ubx'``: a u-blox log (``path``; broadcast ephemerides decoded from the log,
    ``nav`` an optional extra RINEX navigation file merged with them). With it, and with
    RINEX 3 observations, every system of ``systems`` (letters of 'GEC') is used, one
    signal per system (``freq = 'single'``), the ionosphere-free pair where observed
    (``'dual'``) or, by default, ``'auto'``: the choice of :mod:`deepnav.gnss.freq_policy`
    (the same as ``deepnav spp``), the signal choice and group delays of the SPP
    (:mod:`deepnav.gnss.spp_signals`, :mod:`deepnav.process.gnss_input`); weights add
    ``cn0_sigma^2 10^((cn0_ref - C/N0)/10)`` (m^2, C/N0 in dB-Hz) and, with
    ``use_rcv_std``, the receiver-reported code / Doppler sigmas; ``iono_sigma`` (m,
    zenith at L1) is the sigma carried by a system that has no broadcast ionosphere
    model. ``dcb``: a CODE P1-C1 DCB file (``P1C1yymm.DCB``) for a receiver reporting
    C/A code: GPS C1/C1C made P1-equivalent, ``C1 + c DCB`` (:mod:`deepnav.gnss.dcb`)."""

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
    use_tdcp: bool = False          # time-differenced carrier phase rows (u-blox / RINEX phase)
    phase_sigma: float = 0.003      # m, carrier-phase 1-sigma, constant part
    phase_sigma_el: float = 0.003   # m, elevation part (/ sin el)
    tdcp_pairs: str = "all"         # all | disjoint (FilterConfig.tdcp_pairs)
    tdcp_rate_sigma: float = 0.002  # m/s, unmodelled change of a difference (FilterConfig.tdcp_rate_sigma)
    exclude: tuple = ()
    reduce_to: int = 0
    reduce_from: float = 0.0
    q_scale: tuple = (1.0, 3.0, 10.0)
    pos_sigma_min: float = 0.01
    vel_sigma_min: float = 0.01
    max_pos_sigma: float = 10.0
    use_vel: bool = True
    vel_lag: float = 0.0
    systems: str = "GEC"
    freq: str = "auto"
    cn0_sigma: float = 0.3
    cn0_ref: float = 45.0
    use_rcv_std: bool = True
    iono_sigma: float = 5.0
    dcb: str = ""


@dataclass(frozen=True)
class InitConfig:
    """Initialization (module doc). Angles rad, speeds m/s, times s."""

    mode: str = "auto"              # auto | static | moving
    heading: str = "gnss"           # gnss | gyrocompass | search (unknown heading: ins.heading_align)
    static_speed: float = 0.3
    min_static: float = 10.0
    min_speed: float = 2.0
    n_course: int = 5
    pos_sigma: float = 5.0
    vel_sigma: float = 0.2
    att_sigma: tuple = (1.0 * DEG, 1.0 * DEG, 5.0 * DEG)
    clk_sigma: tuple = (10.0, 1.0)
    static_bias_prior: bool = True  # static start: gyro-bias prior sigma from the static mean
    static_spans: bool = True       # gyro bias from the still detector's static spans only (ins.static_detect)


@dataclass(frozen=True)
class FilterSettings:
    coupling: str = "tight"         # tight | loose
    layout: str = "bias17"
    gate: float = 25.0
    huber_k: float = 2.0            # robust Huber weighting of the GNSS rows (engine FilterConfig.huber_k; 0 = off)
    cov_rate: float = 50.0          # Hz
    clk_h0: float = 2e-19
    clk_hm2: float = 2e-20
    instrument_rw: float = 0.0
    smoother: bool = True
    lever_arm: tuple = (0.0, 0.0, 0.0)   # m, body FRD, IMU -> antenna
    nhc: bool = False               # non-holonomic constraint (land vehicle), engine constraints
    nhc_sigma: float = 0.1          # m/s, body lateral and vertical velocity
    nhc_rate: float = 10.0          # Hz, constraint epochs (every sample after the first)
    zupt: bool = False              # zero-velocity updates where the detector says still (process.constraints)
    zupt_sigma: float = 0.02        # m/s, each ECEF velocity component when still
    zaru: bool = False              # zero-angular-rate updates where the detector says static
    zaru_sigma: float = 1e-5        # rad/s, each body rate component when static (+ ARW^2 / Tc)
    zupt_rate: float = 10.0         # Hz, ZUPT/ZARU epochs inside still/static spans
    recover: bool = True            # re-initialise from SPP at a declared divergence (estimation.integrity)
    adapt_noise: bool = True        # inflate ARW/VRW (x4 steps) while the forward pass is inconsistent (process.run)


@dataclass(frozen=True)
class OutageConfig:
    """GNSS withheld in windows (GPS seconds of week of the GNSS week, inclusive):
    ``windows`` ((a, b), ...) and/or the pattern ``start``, ``length``, ``period``,
    ``count`` (windows ``[start + k period, start + k period + length]``, k < count).
    Inside a window no GNSS update is made (the epochs are still recorded, without
    measurements, so the smoother has states there); the result is evaluated against
    ``[run] reference`` (module ``deepnav.process.outage``)."""

    windows: tuple = ()
    start: float = 0.0
    length: float = 0.0
    period: float = 0.0
    count: int = 0

    def all_windows(self) -> tuple:
        w = [tuple(map(float, x)) for x in self.windows]
        w += [(self.start + k * self.period, self.start + k * self.period + self.length) for k in range(self.count)]
        return tuple(sorted(w))


@dataclass(frozen=True)
class ProcessConfig:
    imu: ImuSource
    gnss: GnssSource
    init: InitConfig = field(default_factory=InitConfig)
    filter: FilterSettings = field(default_factory=FilterSettings)
    outage: OutageConfig = field(default_factory=OutageConfig)
    reference: str = ""             # optional RTKLIB .pos reference trajectory
    plots: bool = True
    name: str = "process"
    source: str = "<config>"
    # presets (process.presets): "" = inferred from the data at run time
    platform: str = ""              # pedestrian | vehicle | aircraft | static
    grade: str = ""                 # consumer | industrial | tactical | navigation
    explicit: frozenset = frozenset()   # "section.key" set by the config itself (presets fill the rest)
    # the reference trajectory declared (process.reference_frame)
    reference_height: str = "ellipsoidal"   # ellipsoidal | msl
    reference_undulation: float | None = None   # m, geoid height N (h = H_msl + N); None: the geoid model
    reference_offset: str = "none"  # none | estimate (constant datum offset reference - broadcast GNSS)
    output: str = "imu"             # imu | gnss | "<rate> Hz" (epochs of solution.pos / solution.parquet)


def _convert(fname, base: Path, sec, key, value):
    """One value by its row of the key table (:mod:`deepnav.scenarios.keys`), through the
    shared loader (:func:`deepnav.scenarios.loader.convert`; errors name ``fname`` and ``sec.key``)."""
    from ..scenarios.loader import PROCESS, convert
    row = section_keys(PROCESS.language, sec)[key]
    kind, unit, shape = row.convert_kind

    def fail(reason, sub=""):
        return PROCESS.error(fname, sec, key, reason, sub)
    return convert(value, kind, unit, shape=shape, choices=row.choices, base=base, fail=fail)


def _section(fname, base, doc, sec, skip=(), origins=None):
    """The converted keys of table ``sec``; a message names the file that set the key
    (``origins`` of the loader: keys inherited through ``extends``)."""
    from ..scenarios.loader import PROCESS, check_keys, type_name
    origins = origins or {}
    tab = doc
    for part in sec.split("."):
        tab = tab.get(part, {})
        if not isinstance(tab, dict):
            raise InputError(fname, None, sec, f"expected a table, got {type_name(tab)}")
    tab = {k: v for k, v in tab.items() if k not in skip}    # old names, mixed units: applied by the loader
    for k in tab:
        check_keys({k: None}, section_keys(PROCESS.language, sec), origins.get((sec, k), fname), sec, PROCESS)
    return {k: _convert(origins.get((sec, k), fname), base, sec, k, v) for k, v in tab.items()}


def load_process_config(path) -> ProcessConfig:
    """Read a processing config (TOML). Sections ``[run] [imu] [imu.layout] [gnss] [init]
    [filter] [outage]``; quantities are numbers in the key's default unit or ``"<number> <unit>"``
    strings; relative paths are relative to the config file that sets them. ``extends =
    "other.toml"`` (top level; relative to the file) starts from another config, which
    may extend another (a chain; a cycle is an error); the file's own keys win, table by
    table. Read by the shared loader (:mod:`deepnav.scenarios.loader`, the same as the
    scenario files). Raises :class:`InputError` naming the file and ``section.key`` for an
    unknown key, a wrong type or unit, and the line for a TOML syntax error."""
    from ..io.imu_readers import ImuLayout
    from ..scenarios.loader import PROCESS, check_keys, load_document
    origins: dict = {}
    doc, fname, path = load_document(path, PROCESS, origins=origins)   # UTF-8, TOML (line), extends, old names

    def at(field: str) -> str:          # the file that set ``section.key`` (extends chain)
        sec, _, k = field.rpartition(".")
        return origins.get((sec, k), fname)
    base = path.resolve().parent
    check_keys(doc, {r.section.split(".")[0] for r in keys(PROCESS.language) if r.section}, fname, "", PROCESS)
    run = _section(fname, base, doc, "run", origins=origins)
    auto_off = isinstance(doc.get("imu"), dict) and doc["imu"].get("time_offset") == "auto"   # process.time_offset
    imu = _section(fname, base, doc, "imu", skip=("layout",) + (("time_offset",) if auto_off else ()), origins=origins)
    grade = imu.pop("grade", "")
    if auto_off:
        imu["time_offset_auto"] = True
    if "format" not in imu or "path" not in imu:
        raise InputError(at("imu.format"), None, "imu.format" if "format" not in imu else "imu.path", "required key missing")
    lay = None
    if imu["format"] == "csv":
        lk = _section(fname, base, doc, "imu.layout", origins=origins)
        if "axes" in lk:
            lk["axes"] = tuple(lk["axes"])
        try:
            lay = ImuLayout(**lk)
        except InputError as e:
            raise InputError(fname, None, f"imu.layout.{e.field or ''}".rstrip("."), e.reason) from None
        except (TypeError, ValueError) as e:
            raise InputError(at("imu.layout"), None, "imu.layout", str(e)) from None
        check_ranges(fname, {"imu.layout": lk}, origins)     # what ImuLayout (checked first) leaves open
        if auto_off and lay.time_scale == "rel":
            raise InputError(at("imu.time_offset"), None, "imu.time_offset",
                             "'auto' needs absolute stamps (time_scale 'rel' takes the origin's GPS second of week)")
    elif "layout" in doc.get("imu", {}):
        raise InputError(at("imu.layout"), None, "imu.layout", "only allowed with format = 'csv'")
    gn = _section(fname, base, doc, "gnss", origins=origins)
    if gn.get("format", "psins_mat") == "rinex" and (not gn.get("obs") or not gn.get("nav")):
        raise InputError(at("gnss.obs"), None, "gnss.obs" if not gn.get("obs") else "gnss.nav",
                         "required with format = 'rinex'")
    if gn.get("dcb") and gn.get("format", "psins_mat") not in ("rinex", "ubx"):
        raise InputError(at("gnss.dcb"), None, "gnss.dcb", "only with format = 'rinex' or 'ubx' (C/A code)")
    if gn.get("format") == "ubx" and not gn.get("path"):
        raise InputError(at("gnss.path"), None, "gnss.path", "required with format = 'ubx' (a u-blox .ubx log)")
    if "systems" in gn and (not gn["systems"] or any(c not in "GEC" for c in gn["systems"])
                            or len(set(gn["systems"])) != len(gn["systems"])):
        raise InputError(at("gnss.systems"), None, "gnss.systems", f"expected distinct letters of 'GEC', got {gn['systems']!r}")
    if gn.get("format") == "pos":
        if not gn.get("path"):
            raise InputError(at("gnss.path"), None, "gnss.path", "required with format = 'pos' (an RTKLIB .pos file)")
        if _section(fname, base, doc, "filter", origins=origins).get("coupling", "tight") != "loose":
            raise InputError(at("filter.coupling"), None, "filter.coupling", "format = 'pos' gives positions: needs coupling = 'loose'")
    if gn.get("format", "psins_mat") == "psins_mat" and not gn.get("path"):
        if imu["format"] != "psins_mat":
            raise InputError(at("gnss.path"), None, "gnss.path", "required (the IMU is not a PSINS .mat file)")
        gn["path"] = imu["path"]
    init = _section(fname, base, doc, "init", origins=origins)
    filt = _section(fname, base, doc, "filter", origins=origins)
    out = _section(fname, base, doc, "outage", origins=origins)
    if gn.get("use_tdcp"):            # carrier phase: a receiver's raw data, in the tight filter
        if gn.get("format", "psins_mat") not in ("rinex", "ubx"):
            raise InputError(at("gnss.use_tdcp"), None, "gnss.use_tdcp",
                             "carrier phase needs format = 'rinex' or 'ubx' (raw observations)")
        if filt.get("coupling", "tight") != "tight":
            raise InputError(at("gnss.use_tdcp"), None, "gnss.use_tdcp", "TDCP rows need coupling = 'tight'")
    if out.get("count", 0) and not isinstance(out["count"], bool) and isinstance(out["count"], (int, float)) \
            and out["count"] < 0:
        raise InputError(at("outage.count"), None, "outage.count", f"must be >= 0, got {out['count']}")
    if out.get("count", 0) and not (out.get("length", 0) > 0 and out.get("period", 0) >= out.get("length", 0)):
        raise InputError(at("outage.length"), None, "outage.length", "a window pattern needs length > 0 and period >= length")
    if (lay is not None and lay.time_scale == "tag") and not imu.get("tag"):
        imu["tag"] = imu["path"] + ".tag"
    check_ranges(fname, {"run": run, "imu": imu, "gnss": gn, "init": init, "filter": filt, "outage": out}, origins)
    explicit = frozenset(f"{sec}.{k}" for sec, d in (("imu", imu), ("gnss", gn), ("init", init), ("filter", filt))
                         for k in d) | (frozenset({"imu.time_offset"}) if auto_off else frozenset())
    out_mode = _output_mode(at("run.output"), run.get("output", "imu"))
    if run.get("reference_height") == "msl" and run.get("reference_undulation") is None \
            and gn.get("format") == "pos" and not _same_file(run.get("reference", ""), gn.get("path", "")):
        raise InputError(at("run.reference_height"), None, "run.reference_undulation",
                         "required with reference_height = 'msl' and a .pos GNSS input (the geoid height, m, cannot "
                         "be estimated without a broadcast solution; process.reference_frame)")
    if run.get("reference_offset") == "estimate" and gn.get("format") == "pos":
        raise InputError(at("gnss.format"), None, "gnss.format",
                         "reference_offset = 'estimate' needs a broadcast GNSS solution (raw GNSS input), not 'pos'")
    if (run.get("reference_height") or run.get("reference_offset") or "reference_undulation" in run) \
            and not run.get("reference"):
        raise InputError(at("run.reference_height"), None, "run.reference", "required with reference_height / "
                         "reference_offset / reference_undulation")
    return ProcessConfig(
        imu=ImuSource(layout=lay, **imu), gnss=GnssSource(**gn), init=InitConfig(**init),
        filter=FilterSettings(**filt), outage=OutageConfig(**out), reference=run.get("reference", ""), plots=run.get("plots", True),
        name=run.get("name", path.stem), source=str(path), platform=run.get("platform", ""), grade=grade,
        explicit=explicit, reference_height=run.get("reference_height", "ellipsoidal"),
        reference_undulation=run.get("reference_undulation"), reference_offset=run.get("reference_offset", "none"),
        output=out_mode)


def _same_file(a: str, b: str) -> bool:
    import os
    try:
        return bool(a) and bool(b) and os.path.samefile(a, b)
    except OSError:
        return False


def _output_mode(fname, value: str) -> str:
    """``[run] output``: 'imu' (every output row), 'gnss' (the GNSS epochs) or '<rate> Hz'
    (a regular grid, rate in (0, 1000] Hz); returned normalised ('imu', 'gnss', '<float> Hz')."""
    v = str(value).strip().lower()
    if v in ("imu", "gnss"):
        return v
    parts = v.split()
    try:
        rate = float(parts[0]) if len(parts) == 2 and parts[1] == "hz" else float("nan")
    except ValueError:
        rate = float("nan")
    if not (0.0 < rate <= 1000.0):
        raise InputError(fname, None, "run.output", f"expected 'imu', 'gnss' or '<rate> Hz' with 0 < rate <= 1000, "
                                                    f"got {value!r}")
    return f"{rate:g} Hz"

