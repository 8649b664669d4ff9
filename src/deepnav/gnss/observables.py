"""Simulated pseudorange and pseudorange rate (paper eqs. 3 and 4): the error model on
top of the pure geometry of :mod:`deepnav.gnss.sat_geometry` (satellite sources, light
time, line of sight; its names are re-exported here).

Measurement model (simulation, :func:`simulate_observables`)
------------------------------------------------------------
::

    rho_meas    = rho + c (dt_r - dt_s) + I + T + MP + v_rho
    rhodot_meas = rhodot + c (ddt_r - ddt_s) - dI/dt + dT/dt + v_rhodot

``dt_r, ddt_r`` receiver clock bias and drift (:mod:`deepnav.gnss.rxclock`);
``dt_s = clk_s - TGD`` the satellite L1 C/A clock, ``ddt_s`` its drift; ``I``
ionosphere (Klobuchar scaled by the electron content above the vehicle), ``T``
troposphere (Saastamoinen + mapping), see :mod:`deepnav.gnss.atmosphere`; ``MP``
optional multipath; ``v`` white noise. ``rhodot_meas`` is the carrier (Doppler)
rate ``-lambda f_D``, so the ionospheric term enters with the phase-advance sign.
Measurement epochs are the true reception instants ``t_k``; the receiver's own
time tag is ``t_k + dt_r`` (column ``t_rx_clock_s``). Antenna lever arm: the
antenna is at ``r_l + C_lb l_b`` (default ``l_b = 0``).

Carrier phase (``GnssErrorConfig.carrier_phase``, default off; issue 20)
-------------------------------------------------------------------------
::

    lambda L = rho + c (dt_r - dt_s) - I + T + lambda N_p + lambda S_k + v_phi     (m)

column ``adr_m`` (= ``lambda L``; ``L`` in cycles, RINEX ``L1C``), with the same ``rho``
(inertial, light-time solved range), clocks, ``I`` (the code delay: the phase is
*advanced*, hence ``-I``) and ``T`` as the pseudorange; no multipath. ``lambda = c / f``
of the system's simulated signal (GPS L1 C/A, Galileo E1, QZSS L1: 1575.42 MHz; BeiDou
B1I: 1561.098 MHz; :func:`deepnav.gnss.carrier_sim.carrier_frequency_hz`). Sign: ``L``
grows with the range and ``dL/dt = -D`` with the Doppler ``D = -prr_m_s / lambda`` (Hz;
docs/carrier_phase.md). ``N_p`` an integer ambiguity per pass (uniform in +-1e6 cycles;
a satellite reappearing after a gap starts a new pass), ``S_k`` the slips injected in
the pass so far (``slip_cycles``: +-1 or +-0.5 cycle at an epoch, probability
``slip_prob`` per satellite and epoch, half cycles a fraction ``slip_half_fraction``),
``v_phi`` white noise of 1-sigma ``adr_sigma_m`` from C/N0 (PLL thermal noise, loop
bandwidth ``pll_bandwidth_hz``, coherent integration ``pll_integration_s``). ``lli``
(int8, RINEX bits): 1 loss of lock at the first epoch of a pass and at a fraction
``slip_flag_fraction`` of the slips (default 0: silent slips), 2 half-cycle ambiguity
unresolved for ``half_cycle_epochs`` epochs from a half-cycle slip. The draws come
from a generator derived from the state of ``rng`` at entry without drawing from it
(:func:`deepnav.gnss.carrier_sim.phase_generator`), so every other column is
bit-identical with the phase on or off. Details: :mod:`deepnav.gnss.carrier_sim`.
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np

from ..constants import C_LIGHT, DEG, SECONDS_PER_WEEK
from ..earth import ecef_to_geodetic
from ..frames import eci_to_ecef
from ..time import GpsTime
from . import atmosphere as atm
from . import carrier_sim as cs
from .linkbudget import LinkBudgetConfig, cn0_dbhz
from .rxclock import ReceiverClockConfig, simulate_clock
from .sat_geometry import (  # noqa: F401
    TAU_NOMINAL_S,
    PreciseSource,
    ReceiverTrack,
    SatelliteCache,
    SatelliteSource,
    SatGeometry,
    TransmitSolution,
    los_geometry,
    predict_epoch_l,
    predict_geometry_ecef,
    predict_geometry_l,
    solve_transmit_ecef,
    solve_transmit_eci,
)
from .visibility import VISIBLE, VisibilityConfig, elevation_azimuth, off_boresight, visibility_flags

__all__ = [
    "SatelliteSource", "PreciseSource", "SatelliteCache", "predict_epoch_l", "ReceiverTrack", "TransmitSolution", "SatGeometry",
    "solve_transmit_eci", "solve_transmit_ecef", "los_geometry", "predict_geometry_l",
    "predict_geometry_ecef", "GnssErrorConfig", "ObservationTable", "simulate_observables",
    "measurement_indices", "write_observations_parquet", "OBS_COLUMNS", "PHASE_COLUMNS", "TAU_NOMINAL_S",
    "DEFAULT_KLOBUCHAR",
]

#: Klobuchar (alpha, beta) used when neither the config nor the source provides one:
#: the GPS broadcast set of 2005-04-02 (station 0759 navigation file header)
DEFAULT_KLOBUCHAR = ((1.118e-08, 1.490e-08, -5.960e-08, -5.960e-08),
                     (8.806e+04, 1.638e+04, -1.966e+05, -1.311e+05))



# ------------------------------------------------------------------------- error model
@dataclass(frozen=True)
class GnssErrorConfig:
    """Switchable measurement error sources of the simulation (SI units).

    * ``white_noise``: ``pr_sigma_m`` / ``prr_sigma_m_s`` 1-sigma white noise (the
      paper's 10 m and 0.3 m/s are 3-sigma: preset :meth:`paper`).
    * ``clock``: receiver clock (:class:`~deepnav.gnss.rxclock.ReceiverClockConfig`).
    * ``orbit_clock``: satellite orbit/clock error of the *truth* relative to what the
      receiver decodes (broadcast): ``'none'`` (truth = broadcast), ``'precise'``
      (truth = the ``precise`` source passed to :func:`simulate_observables`, e.g.
      :class:`PreciseSource` on an SP3), ``'synthetic'`` (a constant radial / along /
      cross-track offset and clock offset per satellite, 1-sigma
      ``orbit_sigma_rac_m`` and ``sat_clock_sigma_m``, typical broadcast SISRE).
    * ``iono``: Klobuchar from the broadcast header (``nav.klobuchar``), or
      ``klobuchar`` = (alpha (4,), beta (4,)) if given, or, when neither exists (the
      embedded nominal constellation), :data:`DEFAULT_KLOBUCHAR` (the broadcast set of
      2 April 2005, a mid-solar-cycle day); scaled by the electron content above the
      vehicle (zero above 1000 km). ``tropo``: Saastamoinen, standard
      atmosphere, mapping ``tropo_mapping`` ('niell' or 'sine'), decaying above the
      tropopause, zero above 50 km. ``atmosphere_rates``: include ``-dI/dt + dT/dt``
      in the pseudorange rate.
    * ``multipath``: per-satellite first-order Gauss-Markov on the pseudorange,
      correlation time ``multipath_tau_s``, elevation-dependent 1-sigma
      ``s(el) = s90 + (s0 - s90) exp(-el / el_scale)``.
    * ``carrier_phase``: add the L1 carrier phase columns (:data:`PHASE_COLUMNS`; model
      in the module doc): PLL loop bandwidth ``pll_bandwidth_hz`` (B_L, Hz, default 10)
      and coherent integration ``pll_integration_s`` (T, s, default 0.02: one navigation
      bit) of the thermal-noise sigma; cycle slips with probability ``slip_prob`` per
      satellite and epoch (default 0), half cycles a fraction ``slip_half_fraction``
      (0.5) of them, flagged by the receiver (LLI bit 0) a fraction
      ``slip_flag_fraction`` (0: silent), LLI bit 1 for ``half_cycle_epochs`` epochs
      after a half-cycle slip (0: never).
    """

    white_noise: bool = True
    pr_sigma_m: float = 10.0 / 3.0
    prr_sigma_m_s: float = 0.1
    clock: ReceiverClockConfig = ReceiverClockConfig()
    orbit_clock: str = "none"
    orbit_sigma_rac_m: tuple[float, float, float] = (0.3, 1.0, 0.6)
    sat_clock_sigma_m: float = 0.5
    iono: bool = True
    klobuchar: tuple | None = None
    tropo: bool = True
    tropo_mapping: str = "niell"
    atmosphere_rates: bool = True
    multipath: bool = False
    multipath_sigma0_m: float = 2.0
    multipath_sigma90_m: float = 0.2
    multipath_el_scale: float = 15.0 * DEG
    multipath_tau_s: float = 10.0
    # carrier phase (issue 20): keep these last (meta "error_config" of a phase-less run
    # is the repr of the fields above, as before they existed: _config_text)
    carrier_phase: bool = False
    pll_bandwidth_hz: float = 10.0
    pll_integration_s: float = 0.02
    slip_prob: float = 0.0
    slip_half_fraction: float = 0.5
    slip_flag_fraction: float = 0.0
    half_cycle_epochs: int = 0

    def __post_init__(self):
        for name in ("slip_prob", "slip_half_fraction", "slip_flag_fraction"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"GnssErrorConfig: key '{name}' must be a probability in [0, 1], got {v!r}")
        for name in ("pll_bandwidth_hz", "pll_integration_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"GnssErrorConfig: key '{name}' must be finite and > 0, got {v!r}")
        if int(self.half_cycle_epochs) != self.half_cycle_epochs or self.half_cycle_epochs < 0:
            raise ValueError(f"GnssErrorConfig: key 'half_cycle_epochs' must be an integer >= 0, got "
                             f"{self.half_cycle_epochs!r}")
        if self.orbit_clock not in ("none", "precise", "synthetic"):
            raise ValueError(f"GnssErrorConfig.orbit_clock: {self.orbit_clock!r}, expected "
                             "'none', 'precise' or 'synthetic'")
        if self.tropo_mapping not in ("niell", "sine"):
            raise ValueError(f"GnssErrorConfig.tropo_mapping: {self.tropo_mapping!r}")

    @classmethod
    def paper(cls) -> "GnssErrorConfig":
        """The paper's receiver: 10 m / 0.3 m/s at 3-sigma white noise, TCXO clock,
        Klobuchar and Saastamoinen/Niell atmosphere, no orbit error, no multipath."""
        return cls()

    @classmethod
    def perfect(cls) -> "GnssErrorConfig":
        """Every error source off: measurements equal the geometry (plus nothing)."""
        return cls(white_noise=False, clock=ReceiverClockConfig(enabled=False), iono=False,
                   tropo=False, atmosphere_rates=False)


#: column -> (unit, description) of :class:`ObservationTable` (and its Parquet file)
OBS_COLUMNS = {
    "k": ("-", "index of the epoch in the truth sample grid (int64)"),
    "t_s": ("s", "processing time of the true reception epoch, since t0"),
    "week": ("-", "GPST week of reception (int32)"),
    "sow_s": ("s", "GPST seconds of week of reception"),
    "t_rx_clock_s": ("s", "receiver time tag t_s + dt_r (s since t0)"),
    "sat": ("-", "satellite id, e.g. 'G05'"),
    "pr_m": ("m", "pseudorange rho + c(dt_r - dt_s) + I + T + MP + noise"),
    "prr_m_s": ("m/s", "pseudorange rate rhodot + c(ddt_r - ddt_s) - dI/dt + dT/dt + noise"),
    "cn0_dbhz": ("dB-Hz", "carrier-to-noise density"),
    "el_rad": ("rad", "elevation above the local geodetic horizon"),
    "az_rad": ("rad", "azimuth from north toward east"),
    "flags": ("-", "visibility bit word, see deepnav.gnss.visibility.FLAG_DOC (int16)"),
    "range_m": ("m", "true geometric range (inertial, light-time solved)"),
    "range_rate_m_s": ("m/s", "true geometric range rate"),
    "rx_clk_s": ("s", "true receiver clock bias dt_r"),
    "rx_clk_drift": ("s/s", "true receiver clock drift"),
    "sat_clk_s": ("s", "true satellite L1 clock dt_s (incl. relativistic, minus TGD)"),
    "iono_m": ("m", "true ionospheric code delay"),
    "tropo_m": ("m", "true tropospheric delay"),
    "multipath_m": ("m", "true multipath error"),
    # carrier phase: present only with GnssErrorConfig.carrier_phase (PHASE_COLUMNS)
    "adr_m": ("m", "carrier phase x wavelength, lambda L = rho + c(dt_r - dt_s) - I + T + lambda (N + slips so far)"
                   " + noise (L in cycles grows with the range)"),
    "adr_sigma_m": ("m", "1-sigma of the phase noise (PLL thermal noise from C/N0)"),
    "lli": ("-", "RINEX loss-of-lock indicator of the phase (int8): bit 0 loss of lock (first epoch of a pass, "
                 "flagged slips), bit 1 half-cycle ambiguity unresolved"),
    "slip_cycles": ("cycles", "true cycle slip injected at this epoch (0 none, +-1 or +-0.5)"),
}
#: the columns of :data:`OBS_COLUMNS` only written with ``GnssErrorConfig.carrier_phase``
PHASE_COLUMNS = ("adr_m", "adr_sigma_m", "lli", "slip_cycles")
_PHASE_FIELDS = ("carrier_phase", "pll_bandwidth_hz", "pll_integration_s", "slip_prob", "slip_half_fraction",
                 "slip_flag_fraction", "half_cycle_epochs")


def _config_text(cfg: GnssErrorConfig) -> str:
    """``repr(cfg)``, without the carrier-phase fields when the phase is off (the text a
    phase-less run wrote before they existed: its Parquet metadata is unchanged)."""
    if cfg.carrier_phase:
        return repr(cfg)
    body = ", ".join(f"{f.name}={getattr(cfg, f.name)!r}" for f in dataclasses.fields(cfg)
                     if f.name not in _PHASE_FIELDS)
    return f"{type(cfg).__qualname__}({body})"


@dataclass(frozen=True)
class ObservationTable:
    """Simulated measurements, one row per (epoch, satellite); ``columns`` maps the
    names of :data:`OBS_COLUMNS` to (M,) arrays. ``t0`` the run epoch."""

    columns: dict
    t0: GpsTime
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name):
        return self.columns[name]

    def __len__(self):
        return len(self.columns["t_s"])

    def to_arrow(self):
        import pyarrow as pa
        present = {k: v for k, v in OBS_COLUMNS.items() if k in self.columns}
        md = {f"unit.{k}": v[0] for k, v in present.items()}
        md.update({f"doc.{k}": v[1] for k, v in present.items()})
        md.update({"t0_week": str(self.t0.week), "t0_sow": repr(self.t0.sow)})
        md.update({str(k): str(v) for k, v in self.meta.items()})
        arrays = {k: pa.array(np.asarray(self.columns[k])) for k in OBS_COLUMNS if k in self.columns}
        tbl = pa.table(arrays)
        return tbl.replace_schema_metadata({k.encode(): v.encode() for k, v in md.items()})


def write_observations_parquet(table: ObservationTable, path) -> None:
    """Write the table to Parquet atomically (temporary file in the same directory,
    then ``os.replace``). Units and descriptions go into the schema metadata."""
    import pyarrow.parquet as pq
    path = os.fspath(path)
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".obs_", suffix=".parquet.tmp", dir=d)
    os.close(fd)
    try:
        pq.write_table(table.to_arrow(), tmp)
        m = os.umask(0o022)
        os.umask(m)
        os.chmod(tmp, 0o666 & ~m)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def measurement_indices(t, rate_hz: float | None) -> np.ndarray:
    """Indices k of a uniform grid t (N,) that fall on a measurement grid of rate_hz
    (every ``step = 1/(rate dt)`` samples, which must be an integer); None = all."""
    t = np.asarray(t, dtype=float)
    if rate_hz is None or t.size < 2:
        return np.arange(t.size)
    dt = float(t[1] - t[0])
    step = 1.0 / (rate_hz * dt)
    istep = int(round(step))
    if istep < 1 or abs(step - istep) > 1e-6 * step:
        raise ValueError(f"measurement rate {rate_hz} Hz is not a whole divisor of the "
                         f"sample rate {1.0 / dt:.9g} Hz")
    return np.arange(0, t.size, istep)


def _rac_offset(r, v, rac):
    """ECI/ECEF offset from (radial, along, cross) components, (N,3)."""
    er = r / np.linalg.norm(r, axis=-1, keepdims=True)
    h = np.cross(r, v)
    ec = h / np.linalg.norm(h, axis=-1, keepdims=True)
    ea = np.cross(ec, er)
    return rac[0] * er + rac[1] * ea + rac[2] * ec


def _gauss_markov(n, dt, tau, rng):
    from scipy.signal import lfilter
    phi = np.exp(-dt / tau)
    w = rng.standard_normal(n) * np.sqrt(1.0 - phi * phi)
    x0 = rng.standard_normal()
    return lfilter([1.0], [1.0, -phi], w, zi=[phi * x0])[0]


_GEOMETRY_CACHE: dict = {}


def _fingerprint(*arrays):
    """A content key for large arrays (shape + a strided sample + the sum)."""
    key = []
    for a in arrays:
        a = np.ascontiguousarray(a)
        flat = a.reshape(-1)
        key.append((a.shape, float(flat.sum()), flat[:: max(1, flat.size // 64)].tobytes()))
    return tuple(key)


def _sat_geometry(tx, t, r_i, v_i, r_rx_e, lat, lon, h, C_lb, frame, vis, link, cfg, klob, tow, doy, dt_meas, n):
    """Deterministic part of one satellite's measurements: (rho, rhodot, el, az, flags,
    C/N0, iono, tropo, d(tropo - iono)/dt, dt_s - TGD, satellite clock drift)."""
    valid = tx.valid
    rho, u_i, rr, _ = los_geometry(r_i, v_i, tx.r, tx.v)
    rs_e = eci_to_ecef(t, tx.r)             # satellite in ECEF(t_rx) axes (Sagnac-rotated)
    with np.errstate(invalid="ignore"):
        el, az = elevation_azimuth(r_rx_e, rs_e)
    if vis.boresight_b is not None and C_lb is not None:
        u_l = np.einsum("ij,nj->ni", frame.C_li, u_i)
        theta = off_boresight(u_l, C_lb, vis.boresight_b)
        fov_theta = theta
    else:
        theta = np.pi / 2.0 - el                # antenna pointing up
        fov_theta = None
    flags = visibility_flags(vis, r_rx_e, rs_e, h, el, fov_theta, valid)
    cn0 = cn0_dbhz(rho, theta, link, in_atmosphere=h < atm.TROPO_TOP_M)
    iono = np.zeros(n)
    if klob is not None:
        iono = atm.iono_delay_m(klob[0], klob[1], lat, lon, h, az, el, tow)
    tropo = atm.tropo_delay_m(lat, h, el, doy, cfg.tropo_mapping) if cfg.tropo else np.zeros(n)
    if cfg.atmosphere_rates and n > 1:
        d_atm = np.gradient(tropo - iono, dt_meas)
    else:
        d_atm = np.zeros(n)
    return rho, rr, el, az, flags, cn0, iono, tropo, d_atm, tx.clk_s - tx.tgd_s, tx.clk_drift


def simulate_observables(track: ReceiverTrack, nav, t0: GpsTime, cfg: GnssErrorConfig,
                         rng: np.random.Generator, rate_hz: float | None = 100.0,
                         sats=None, precise=None, vis: VisibilityConfig = VisibilityConfig(),
                         link: LinkBudgetConfig = LinkBudgetConfig(),
                         keep_invisible: bool = False,
                         phase_rng: np.random.Generator | None = None) -> ObservationTable:
    """Simulate pseudorange and pseudorange rate for every satellite at ``rate_hz``.

    track: receiver in l (see :class:`ReceiverTrack`; a Truth can be wrapped with
    :meth:`ReceiverTrack.from_truth`); nav: broadcast source (``sat_state``,
    ``satellites()``, ``klobuchar``); t0 the run epoch; sats: ids to simulate
    (default all GPS satellites of ``nav``); precise: truth satellite source for
    ``orbit_clock='precise'``. Vectorized over time per satellite; rows are sorted
    by epoch then satellite, and only visible rows are kept unless
    ``keep_invisible``. Random draws in a fixed order from ``rng``: receiver clock,
    then per satellite (sorted) orbit offset, multipath, pseudorange noise, rate noise.
    With ``cfg.carrier_phase`` the phase columns are drawn from ``phase_rng``, by default
    :func:`~deepnav.gnss.carrier_sim.phase_generator` of ``rng`` at entry (``rng`` is
    neither advanced nor modified by it), per satellite in the same order.
    """
    if cfg.orbit_clock == "precise" and precise is None:
        raise ValueError("GnssErrorConfig.orbit_clock='precise' needs a precise source")
    idx = measurement_indices(track.t, rate_hz)
    t = track.t[idx]
    n = t.size
    k_index = idx if track.index is None else np.asarray(track.index)[idx]
    r_l, v_l = track.r_l[idx], track.v_l[idx]
    frame = track.frame
    r_i, v_i = frame.to_eci(r_l, v_l)
    r_rx_e = eci_to_ecef(t, r_i)
    lat, lon, h = ecef_to_geodetic(r_rx_e)
    C_lb = None if track.C_lb is None else track.C_lb[idx]
    dt_meas = float(t[1] - t[0]) if n > 1 else 1.0
    prng = model = None
    if cfg.carrier_phase:          # before any draw: derived from rng's state at entry
        prng = phase_rng if phase_rng is not None else cs.phase_generator(rng)
        model = cs.PhaseModel(bandwidth_hz=cfg.pll_bandwidth_hz, integration_s=cfg.pll_integration_s,
                              slip_prob=cfg.slip_prob, slip_half_fraction=cfg.slip_half_fraction,
                              slip_flag_fraction=cfg.slip_flag_fraction,
                              half_cycle_epochs=int(cfg.half_cycle_epochs))
    clk_b, clk_d = simulate_clock(cfg.clock, n, dt_meas, rng)

    gps = t0 + 0.0
    tow = np.mod(gps.sow + t, SECONDS_PER_WEEK)
    day0 = gps.to_datetime()
    doy = (day0 - _dt.datetime(day0.year, 1, 1)).total_seconds() / 86400.0 + 1.0 + t / 86400.0
    klob = None
    if cfg.iono:
        klob = cfg.klobuchar or getattr(nav, "klobuchar", None) or DEFAULT_KLOBUCHAR

    if sats is None:
        sats = [s for s in nav.satellites() if s.startswith("G")]
    sats = sorted(sats)
    truth_src = precise if cfg.orbit_clock == "precise" else nav
    out = {k: [] for k in OBS_COLUMNS if cfg.carrier_phase or k not in PHASE_COLUMNS}
    # The noise-free geometry of a satellite depends only on the receiver track, the
    # truth ephemeris, t0 and the visibility/link/atmosphere settings: Monte Carlo runs
    # over the same trajectory share it (memoized), and only the random error terms are
    # drawn per run. Synthetic orbit errors change the geometry, so they bypass the cache.
    cache_key = None
    if cfg.orbit_clock != "synthetic":
        cache_key = (_fingerprint(t, r_i, v_i), id(truth_src), t0, vis, link, cfg.iono,
                     repr(klob), cfg.tropo, cfg.tropo_mapping, cfg.atmosphere_rates,
                     None if C_lb is None else _fingerprint(C_lb))
    for sat in sats:
        g = _GEOMETRY_CACHE.get((cache_key, sat)) if cache_key is not None else None
        if g is None or g[0] is not truth_src:
            tx = solve_transmit_eci(truth_src, sat, t0, t, r_i)
            if cfg.orbit_clock == "synthetic":
                rac = np.asarray(cfg.orbit_sigma_rac_m) * rng.standard_normal(3)
                dclk = cfg.sat_clock_sigma_m * rng.standard_normal() / C_LIGHT
                off = _rac_offset(tx.r, tx.v, rac)
                tx = dataclasses.replace(tx, r=tx.r + off, clk_s=tx.clk_s + dclk)
            geo = _sat_geometry(tx, t, r_i, v_i, r_rx_e, lat, lon, h, C_lb, frame, vis, link, cfg, klob,
                                tow, doy, dt_meas, n)
            if cache_key is not None:
                if len(_GEOMETRY_CACHE) > 256:
                    _GEOMETRY_CACHE.clear()
                _GEOMETRY_CACHE[(cache_key, sat)] = (truth_src, geo)
        else:
            geo = g[1]
        rho, rr, el, az, flags, cn0, iono, tropo, d_atm, dts, clk_drift = geo
        mp = np.zeros(n)
        if cfg.multipath:
            s_el = cfg.multipath_sigma90_m + (cfg.multipath_sigma0_m - cfg.multipath_sigma90_m) \
                * np.exp(-np.maximum(el, 0.0) / cfg.multipath_el_scale)
            mp = s_el * _gauss_markov(n, dt_meas, cfg.multipath_tau_s, rng)
        if cfg.white_noise:
            npr = cfg.pr_sigma_m * rng.standard_normal(n)
            nprr = cfg.prr_sigma_m_s * rng.standard_normal(n)
        else:
            npr = nprr = np.zeros(n)
        pr = rho + C_LIGHT * (clk_b - dts) + iono + tropo + mp + npr
        prr = rr + C_LIGHT * (clk_d - clk_drift) + d_atm + nprr

        keep = np.ones(n, bool) if keep_invisible else (flags & VISIBLE).astype(bool)
        cols = dict(k=k_index, t_s=t, week=np.full(n, gps.week, np.int32) + ((gps.sow + t) // SECONDS_PER_WEEK).astype(np.int32),
                    sow_s=tow, t_rx_clock_s=t + clk_b, sat=np.full(n, sat), pr_m=pr,
                    prr_m_s=prr, cn0_dbhz=cn0, el_rad=el, az_rad=az, flags=flags,
                    range_m=rho, range_rate_m_s=rr, rx_clk_s=clk_b, rx_clk_drift=clk_d,
                    sat_clk_s=dts, iono_m=iono, tropo_m=tropo, multipath_m=mp)
        if prng is not None:
            geo_phase = rho + C_LIGHT * (clk_b - dts) - iono + tropo
            cols.update(cs.simulate_phase(model, prng, cs.wavelength_m(sat), geo_phase, cn0,
                                          (flags & VISIBLE).astype(bool)))
        for kk, vv in cols.items():
            out[kk].append(np.asarray(vv)[keep])
    cat = {k: (np.concatenate(v) if v else np.zeros(0)) for k, v in out.items()}
    order = np.lexsort((cat["sat"], cat["k"])) if len(cat["k"]) else np.zeros(0, int)
    cat = {k: v[order] for k, v in cat.items()}
    cat["k"] = cat["k"].astype(np.int64)
    cat["flags"] = cat["flags"].astype(np.int16)
    cat["week"] = cat["week"].astype(np.int32)
    if "lli" in cat:
        cat["lli"] = cat["lli"].astype(np.int8)
    if "sat" in cat:
        cat["sat"] = cat["sat"].astype(str)
    meta = {"rate_hz": rate_hz, "error_config": _config_text(cfg),
            "klobuchar": repr(None if klob is None else [list(map(float, klob[0])), list(map(float, klob[1]))])}
    return ObservationTable(cat, t0, meta)
