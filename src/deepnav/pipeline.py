"""The pipeline, top to bottom: truth -> sensors -> receiver -> filter -> errors.

    truth      = trajectory generator (ballistic / segments / file)     [truth side]
    imu        = IMU simulator: truth increments + drawn instrument errors + noise
    gnss       = receiver measurements (pseudorange, rate) from ephemerides + errors
    -----------------------------------------------------------------  [filter side]
    epochs     = receiver preprocessing (transmit time, sat clock, nav-frame states)
    init       = INS initial state: truth perturbed by the initial alignment errors
    result     = closed-loop filter over the raw increments and the epochs
    -----------------------------------------------------------------  [analysis]
    errors     = estimate minus truth for every state

The filter side receives only sensor outputs (increments, the measurement table and
the broadcast ephemeris). Randomness: one ``SeedSequence(seed)`` per run, spawned into
independent streams (IMU errors and noise, GNSS noise, initial errors) without
modifying the seed (:func:`seed_streams`), so a seed always gives the same run; Monte
Carlo run ``i`` of base seed ``s`` is the run of the int seed ``s + i`` (``deepnav run
--seed s+i``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .attitude import dcm_to_rotvec, rotvec_to_dcm
from .constants import C_LIGHT
from .estimation.engine import FilterResult, GnssEpochs, LooseEpochs, NavInit, run_filter
from .imu import ImuOutput, draw_errors, simulate_imu
from .scenarios.config import Scenario
from .time import GpsTime
from .trajectory.base import Truth

__all__ = ["Simulation", "RunResult", "make_truth", "make_nav", "simulate", "estimate", "run",
           "compute_errors", "seed_streams"]


@dataclass(frozen=True)
class Simulation:
    scenario: Scenario
    truth: Truth
    imu: ImuOutput
    obs: object            # deepnav.gnss.observables.ObservationTable
    nav: object            # the receiver's broadcast ephemeris (NavigationData)
    t0: GpsTime


@dataclass(frozen=True)
class RunResult:
    sim: Simulation
    result: FilterResult
    errors: dict           # name -> (J, k) arrays: pos, vel, att, params, clock
    epochs: object


def seed_streams(seed) -> dict[str, np.random.Generator]:
    """Independent generators of one run from an int seed or a SeedSequence.

    The streams are the children ``spawn_key + (k,)`` of the seed (k = 0 IMU errors,
    1 IMU noise, 2 GNSS noise, 3 initial errors, 1000 per-satellite biases); an int
    ``s`` is ``SeedSequence(s)``. ``seed`` is never modified: a SeedSequence is copied
    unspawned before spawning (``SeedSequence.spawn`` advances the object it is called
    on), so the same seed gives the same streams in every call (``simulate`` and then
    ``estimate`` of one run, a replay, another process), and ``SeedSequence(s)`` gives
    exactly the streams of ``s``."""
    if isinstance(seed, np.random.SeedSequence):
        ss = np.random.SeedSequence(seed.entropy, spawn_key=tuple(seed.spawn_key), pool_size=seed.pool_size)
    else:
        ss = np.random.SeedSequence(int(seed))
    imu_err, imu_noise, gnss, init = ss.spawn(4)
    # per-satellite biases: a child with a fixed spawn key, built without spawning, so the
    # four streams above are exactly what they were before this stream existed
    sat_bias = np.random.SeedSequence(ss.entropy, spawn_key=tuple(ss.spawn_key) + (1000,))
    return {"imu_errors": np.random.default_rng(imu_err), "imu_noise": np.random.default_rng(imu_noise),
            "gnss": np.random.default_rng(gnss), "init": np.random.default_rng(init),
            "sat_bias": np.random.default_rng(sat_bias)}


@lru_cache(maxsize=4)
def _truth_cached(kind, ballistic, segments, tfile, rate, duration, fmt="columns"):
    if kind == "ballistic":
        from .trajectory.ballistic import ballistic_truth
        return ballistic_truth(ballistic, rate_hz=rate)
    if kind == "segments":
        from .trajectory.segments import segment_truth
        (lat0, lon0, h0, heading0, speed0, bank), legs = segments
        return segment_truth(list(legs), lat0, lon0, h0, heading0, speed0, rate_hz=rate, bank=bank)
    from .trajectory.from_file import truth_from_file
    return truth_from_file(tfile, rate_hz=rate, fmt=fmt)


def make_truth(sc: Scenario) -> Truth:
    return _truth_cached(sc.trajectory_kind, sc.ballistic, sc.segments, sc.trajectory_file, sc.imu_rate,
                         sc.duration, sc.trajectory_format)


def make_nav(sc: Scenario, t0: GpsTime):
    """The broadcast ephemeris (the same object for every run of a process, so the
    measurement geometry can be shared across Monte Carlo runs).

    With ``iono`` on and a source that broadcasts no Klobuchar set (the embedded and
    Groves constellations, a RINEX file without the header lines), the truth applies
    ``GnssErrorConfig.klobuchar`` or ``DEFAULT_KLOBUCHAR`` (observables.py); the same
    set is then put into the receiver's ephemeris, as a broadcast message would carry it,
    so the receiver models the delay the truth applies."""
    err = sc.gnss.errors
    klob = None
    if err.iono:
        from .gnss.observables import DEFAULT_KLOBUCHAR
        k = err.klobuchar or DEFAULT_KLOBUCHAR
        klob = (tuple(map(float, k[0])), tuple(map(float, k[1])))
    return _nav_cached(sc.gnss.source, t0, sc.gnss.systems, klob)


@lru_cache(maxsize=4)
def _nav_cached(source: str, t0: GpsTime, systems: str, klob=None):
    nav = _nav_source(source, t0, systems)
    if klob is not None and nav.klobuchar is None:
        nav = dataclasses.replace(nav, iono={**nav.iono, "GPSA": np.array(klob[0]), "GPSB": np.array(klob[1])})
    return nav


def _nav_source(source: str, t0: GpsTime, systems: str):
    if source == "embedded":
        from .gnss.constellation import default_constellation
        return default_constellation(t0.week, t0.sow, systems=systems)
    if source == "groves":
        from .gnss.constellation import groves_constellation
        return groves_constellation(t0.week, t0.sow)
    from .gnss.rinex_nav import read_rinex_nav
    return read_rinex_nav(source)


def simulate(sc: Scenario, seed=None) -> Simulation:
    """Truth, IMU output and GNSS measurements of one run."""
    from .gnss.observables import ReceiverTrack, simulate_observables
    from .gnss.visibility import VisibilityConfig
    g = seed_streams(sc.seed if seed is None else seed)
    truth = make_truth(sc)
    errors = draw_errors(sc.imu, g["imu_errors"])
    imu = simulate_imu(truth.t[1:], truth.dtheta_b, truth.dv_b, truth.dt, sc.imu, errors, g["imu_noise"])
    t0 = GpsTime.from_datetime(sc.gnss.start, "gpst")
    nav = make_nav(sc, t0)
    vis = VisibilityConfig(el_mask=sc.gnss.el_mask, atmosphere_margin_m=sc.gnss.atmosphere_margin_m,
                           boresight_b=sc.gnss.boresight_b, fov_half_angle=sc.gnss.fov_half_angle)
    sats = [s for s in nav.satellites() if s[0] in sc.gnss.systems]
    obs = simulate_observables(ReceiverTrack.from_truth(truth), nav, t0, sc.gnss.errors, g["gnss"],
                               rate_hz=sc.gnss.rate, sats=sats, vis=vis)
    obs = _add_sat_biases(obs, sc, g["sat_bias"])
    return Simulation(sc, truth, imu, obs, nav, t0)


def _add_sat_biases(obs, sc: Scenario, rng: np.random.Generator):
    """Per-satellite constant pseudorange biases (Groves 2013, Initialize_GNSS_biases,
    eqs. 9.79-9.80), one draw per satellite (sorted names) at its first elevation el
    above the mask::

        b = s_sis n1 + s_iono / sqrt(1 - 0.899 cos^2 el) n2 + s_tropo / sqrt(1 - 0.998 cos^2 el) n3

    added to ``pr_m`` (truth side; column ``sat_bias_m`` keeps them). No-op when the
    three sigmas are 0."""
    g = sc.gnss
    if not (g.sat_bias_sis or g.sat_bias_iono_zenith or g.sat_bias_tropo_zenith) or len(obs) == 0:
        return obs
    sat = np.asarray(obs["sat"])
    el = np.asarray(obs["el_rad"], dtype=float)
    bias = np.zeros(len(sat))
    for name in sorted(set(sat.tolist())):
        m = sat == name
        e = el[m]
        above = e >= g.el_mask
        e0 = e[np.argmax(above)] if above.any() else e[0]
        c2 = np.cos(e0) ** 2
        n = rng.standard_normal(3)
        bias[m] = (g.sat_bias_sis * n[0] + g.sat_bias_iono_zenith / np.sqrt(1 - 0.899 * c2) * n[1]
                   + g.sat_bias_tropo_zenith / np.sqrt(1 - 0.998 * c2) * n[2])
    cols = dict(obs.columns)
    cols["pr_m"] = np.asarray(cols["pr_m"], dtype=float) + bias
    cols["sat_bias_m"] = bias
    return dataclasses.replace(obs, columns=cols)


def _apply_events(ep: GnssEpochs, sc: Scenario, dt: float) -> GnssEpochs:
    ok = ep.ok.copy()
    t = ep.idx * dt
    for w in sc.outages:
        ok[(t >= w.start) & (t < w.start + w.duration)] = False
    for w in sc.few_satellites:
        m = (t >= w.start) & (t < w.start + w.duration)
        if not m.any():
            continue
        first = np.argmax(m)
        keep = np.nonzero(ok[first])[0][: w.count]
        drop = np.ones(ok.shape[1], bool)
        drop[keep] = False
        ok[np.ix_(m, drop)] = False
    return dataclasses.replace(ep, ok=ok)


def receiver_epochs(sim: Simulation, spp=None, tdcp: bool | None = None) -> GnssEpochs:
    """The receiver's tight epochs of a simulation; with ``tdcp`` (default: the scenario's
    layout has the block ``clone``) also the carrier phase and its continuity
    (:func:`receiver_phase`)."""
    from .gnss.preprocess import dense_epochs, prepare_tight
    sc = sim.scenario
    week0, sow, sats, pr, prr, k = dense_epochs(sim.obs)
    keep = k >= 1
    err = sc.gnss.errors
    approx = None
    if err.iono or err.tropo:
        spp = spp if spp is not None else receiver_spp(sim)
        approx = _fill_positions(spp.r_e)
    tu = sc.tuning
    pr_sig = err.pr_sigma_m if tu.pr_sigma is None else tu.pr_sigma
    prr_sig = err.prr_sigma_m_s if tu.prr_sigma is None else tu.prr_sigma
    ph = {}
    if tdcp is None:
        tdcp = "clone" in sc.filter.layout
    if tdcp:
        if "adr_m" not in sim.obs.columns:
            raise ValueError(f"{sc.name}: the filter's TDCP rows ([filter] use_tdcp, block 'clone') need the "
                             f"simulated carrier phase ([gnss] carrier_phase = true)")
        adr, adr_sig, cont = receiver_phase(sim, sats)
        ph = dict(adr=adr[keep], adr_sigma=adr_sig[keep], adr_cont=cont[keep])
    ep = prepare_tight(week0, sow[keep], k[keep], sats, pr[keep], prr[keep], sim.nav, sim.t0,
                       sim.truth.frame, sc.filter.frame, sim.truth.dt, pr_sig, prr_sig,
                       approx_r_e=None if approx is None else approx[keep], iono=err.iono, tropo=err.tropo, **ph)
    return _apply_events(ep, sc, sim.truth.dt)


def receiver_phase(sim: Simulation, sats):
    """What the receiver knows of its carrier phase, dense (E, S) in the epoch/satellite
    order of :func:`deepnav.gnss.preprocess.dense_epochs`: ``adr`` m (``adr_m``), its
    sigma (``adr_sigma_m``, the receiver's own C/N0-based figure), and the continuity
    since the previous epoch from the receiver-side cycle-slip tests (:func:`deepnav.gnss.
    cycle_slips.detect_slips` over the observations as the receiver logs them: LLI,
    half-cycle state, gaps, geometry-free where two frequencies; the Doppler test is left to
    the filter's screen of every difference;
    :func:`deepnav.gnss.rinex_obs_writer.observation_data`). The simulator's truth columns
    (``slip_cycles``) are not read."""
    from .gnss.cycle_slips import FLAG_GAP, FLAG_GF, FLAG_HALF, FLAG_LLI, detect_slips
    from .gnss.rinex_obs_writer import observation_data
    obs = sim.obs
    kk = np.asarray(obs["k"])
    ks, inv = np.unique(kk, return_inverse=True)
    col = {s: i for i, s in enumerate(sats)}
    j = np.array([col[s] for s in np.asarray(obs["sat"]).tolist()], dtype=np.int64)
    E, S = ks.size, len(sats)
    adr = np.full((E, S), np.nan)
    sig = np.zeros((E, S))
    adr[inv, j] = obs["adr_m"]
    sig[inv, j] = obs["adr_sigma_m"]
    od = observation_data(obs)
    res = detect_slips(od)
    # the Doppler test is left to the filter: its INS-predicted phase change screens every
    # difference (_epoch.tdcp_screen) at a fraction of the integrated Doppler's error (a
    # pedestrian's 0.1 m/s Doppler at 5 Hz misses a third of the half cycles and alarms on
    # 0.7 % of the epochs)
    bad = FLAG_LLI | FLAG_HALF | FLAG_GAP | FLAG_GF
    brk = np.zeros((E, S), bool)
    oc = {s: i for i, s in enumerate(od.sats)}
    for fl in res.flags.values():
        for s, i in col.items():
            if s in oc:
                brk[:, i] |= (fl[:, oc[s]] & bad) != 0
    return adr, sig, ~brk


def _fill_positions(r):
    r = np.array(r, dtype=float)
    ok = np.all(np.isfinite(r), axis=1)
    if not ok.any():
        raise ValueError("no single-point fix available for the atmosphere corrections")
    idx = np.where(ok, np.arange(len(r)), 0)
    idx = np.maximum.accumulate(idx)
    first = np.argmax(ok)
    idx[:first] = first
    return r[idx]


def receiver_spp(sim: Simulation, rate_hz: float | None = None):
    """The receiver's single-point solution (every epoch, or decimated to ``rate_hz``)."""
    from .gnss.preprocess import dense_epochs
    from .gnss.spp import SppConfig, solve_spp
    sc = sim.scenario
    week0, sow, sats, pr, prr, k = dense_epochs(sim.obs)
    if rate_hz is not None:
        step = max(1, int(round(sc.gnss.rate / rate_hz)))
        sel = np.arange(0, len(k), step)
        sow, pr, prr, k = sow[sel], pr[sel], prr[sel], k[sel]
    # the receiver knows its own noise level: weights from the scenario's white-noise sigmas
    # (the SppConfig defaults describe a geodetic receiver, 10x better than the paper's)
    err = sc.gnss.errors
    cfg = SppConfig(iono=err.iono, tropo=err.tropo, el_mask=0.0, systems=sc.gnss.systems,
                    sigma_a_m=err.pr_sigma_m, sigma_b_m=0.0, sigma_eph_m=0.0,
                    prr_sigma_m_s=err.prr_sigma_m_s)
    sol = solve_spp(week0, sow, sats, pr, sim.nav, cfg, prr=prr)
    return dataclasses.replace(sol, meta={**sol.meta, "k": k})


def loose_epochs(sim: Simulation, rate_hz: float = 10.0) -> LooseEpochs:
    """Position/velocity fixes from the receiver's SPP, in the nav frame."""
    sc = sim.scenario
    sol = receiver_spp(sim, rate_hz)
    k = np.asarray(sol.meta["k"])
    ok = sol.valid & np.all(np.isfinite(sol.r_e), axis=1) & np.all(np.isfinite(sol.v_e), axis=1) & (k >= 1)
    t = k * sim.truth.dt
    if sc.filter.frame == "l":
        r_n, v_n = sim.truth.frame.from_ecef(t, np.where(ok[:, None], sol.r_e, 0), np.where(ok[:, None], sol.v_e, 0))
    else:
        r_n, v_n = sol.r_e, sol.v_e
    z = np.concatenate([r_n, v_n], axis=1)
    # full 6x6 covariance of each fix (position and velocity solved separately), rotated
    # into the nav frame: l axes at time t are C_le(t) = (C_el(t))^T
    cov = np.zeros((len(k), 6, 6))
    cov[:, :3, :3] = sol.cov_x[:, :3, :3]
    cov[:, 3:, 3:] = sol.cov_v[:, :3, :3]
    if sc.filter.frame == "l":
        C_le = np.swapaxes(sim.truth.frame.dcm_el(t), 1, 2)
        R = np.zeros((len(k), 6, 6))
        R[:, :3, :3] = C_le
        R[:, 3:, 3:] = C_le
        cov = R @ cov @ np.swapaxes(R, 1, 2)
    good = np.all(np.isfinite(cov.reshape(len(k), -1)), axis=1)
    ok &= good
    cov[~good] = np.eye(6)
    t_ = sim.truth.dt * k
    for w in sc.outages:
        ok &= ~((t_ >= w.start) & (t_ < w.start + w.duration))
    for w in sc.few_satellites:
        if w.count < 4:
            ok &= ~((t_ >= w.start) & (t_ < w.start + w.duration))
    return LooseEpochs(k[ok].astype(np.int64), np.ascontiguousarray(z[ok]), cov=np.ascontiguousarray(cov[ok]))


def initial_state(sim: Simulation, rng: np.random.Generator, epochs: GnssEpochs | None) -> NavInit:
    """Truth at t = 0 perturbed by the initial errors (1-sigma of the filter config):
    ``C_hat = (I - [phi x]) C``, ``phi ~ N(0, att_sigma^2)`` per axis of the nav frame.
    The clock starts from the first epoch's pseudoranges (receiver-side). Fixed initial
    errors of ``sc.tuning`` (NED axes at the start, see FilterTuning) replace the draws:
    ``C_hat = C_xn C(-delta) C_nx C`` (x the nav frame), ``dr = C_xn dr_n``, ``dv = C_xn dv_n``."""
    sc, tr = sim.scenario, sim.truth
    fc = sc.filter
    tu = sc.tuning
    phi = rng.standard_normal(3) * np.asarray(fc.att_sigma)
    dr = rng.standard_normal(3) * fc.pos_sigma
    dv = rng.standard_normal(3) * fc.vel_sigma
    r_e, v_e, C_eb = tr.ecef()
    if fc.frame == "l":
        C, v, r = tr.C_lb[0], tr.v_l[0], tr.r_l[0]
    else:
        C, v, r = C_eb[0], v_e[0], r_e[0]
    C_hat = rotvec_to_dcm(-phi) @ C
    if tu.init_att_ned is not None or tu.init_pos_ned is not None or tu.init_vel_ned is not None:
        from .attitude import dcm_nb_from_euler
        from .earth import dcm_en_ned, ecef_to_geodetic
        lat, lon, _ = ecef_to_geodetic(r_e[0])
        C_xn = dcm_en_ned(lat, lon)                                   # n -> e
        if fc.frame == "l":
            C_xn = tr.frame.dcm_el(np.array([0.0]))[0].T @ C_xn      # n -> l
        if tu.init_att_ned is not None:
            D = np.swapaxes(dcm_nb_from_euler(*(-np.asarray(tu.init_att_ned))), -1, -2)   # C(-delta)
            C_hat = C_xn @ D @ C_xn.T @ C
        if tu.init_pos_ned is not None and not isinstance(tu.init_pos_ned, str):
            dr = C_xn @ np.asarray(tu.init_pos_ned, dtype=float)
        if tu.init_vel_ned is not None and not isinstance(tu.init_vel_ned, str):
            dv = C_xn @ np.asarray(tu.init_vel_ned, dtype=float)
    r_hat, v_hat = r + dr, v + dv
    if "spp" in (tu.init_pos_ned, tu.init_vel_ned):   # receiver side: first valid fix (Groves' Demo 7)
        sol = receiver_spp(sim)
        kk = np.asarray(sol.meta["k"])
        ok = np.flatnonzero(sol.valid & np.all(np.isfinite(sol.r_e), 1) & np.all(np.isfinite(sol.v_e), 1))
        if not ok.size:
            raise ValueError("[filter.initial_errors] pos_ned/vel_ned = \"spp\": no single-point fix with velocity in the run")
        i = ok[0]
        t_i = kk[i] * tr.dt
        r_f, v_f = sol.r_e[i] - sol.v_e[i] * t_i, sol.v_e[i]      # back to t = 0 at constant velocity
        if fc.frame == "l":
            rl, vl = tr.frame.from_ecef(np.array([0.0]), r_f[None, :], v_f[None, :])
            r_f, v_f = rl[0], vl[0]
        if tu.init_pos_ned == "spp":
            r_hat = r_f
        if tu.init_vel_ned == "spp":
            v_hat = v_f
    cdt = cddt = 0.0
    if epochs is not None and epochs.idx.size:
        okk = epochs.ok[0]
        if okk.any():
            rho = np.linalg.norm(epochs.sat_pos[0, okk] - r_hat, axis=1)
            cdt = float(np.median(epochs.pr[0, okk] - rho))
            u = (epochs.sat_pos[0, okk] - r_hat) / rho[:, None]
            cddt = float(np.median(epochs.prr[0, okk] - np.einsum("ij,ij->i", epochs.sat_vel[0, okk] - v_hat, u)))
    return NavInit(C_hat, v_hat, r_hat, cdt, cddt)


def estimate(sim: Simulation, seed=None, mode: str | None = None, cfg=None, kind: str = "ekf"):
    """Run the configured filter (``kind`` 'ekf' or 'ukf', the sigma-point variant) on a
    simulation. Returns (FilterResult, measurements)."""
    sc = sim.scenario
    g = seed_streams(sc.seed if seed is None else seed)
    mode = mode or sc.filter_mode
    cfg = cfg or sc.filter
    spec = sc.tuning.spec if sc.tuning.spec is not None else sc.imu     # the filter's noise model
    if mode != "none" and len(sim.obs["sat"]) == 0:
        # every command that runs the filter (run, montecarlo, observability, paper, ...):
        # an input error naming the scenario, not numpy's "array of sample points is empty"
        import os
        src = str(getattr(sc, "source", "") or "")
        label = os.path.basename(src) if src and not src.startswith(("preset", "<")) else (src or repr(sc.name))
        raise ValueError(f"{label}: no GNSS measurement was simulated (check [gnss] el_mask, fov_half_angle, "
                         f"systems, start); a {mode} run needs some ([filter] coupling = \"none\" for pure INS)")
    epochs = receiver_epochs(sim, tdcp="clone" in cfg.layout)
    if mode == "loose":
        meas = loose_epochs(sim)
    elif mode == "tight":
        meas = epochs
    else:
        meas = None
    init = initial_state(sim, g["init"], epochs)
    if kind == "ukf":
        from .estimation.ukf import run_ukf
        res = run_ukf(sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, cfg, spec, meas)
    elif kind == "ekf":
        res = run_filter(sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, cfg, spec, meas)
    else:
        raise ValueError(f"filter kind: expected 'ekf' or 'ukf', got {kind!r}")
    return res, meas


def compute_errors(sim: Simulation, res: FilterResult) -> dict:
    """Estimate minus truth at the filter's output times (nav frame of the filter)."""
    tr = sim.truth
    j = res.out_idx
    if res.frame == "l":
        r, v, C = tr.r_l[j], tr.v_l[j], tr.C_lb[j]
    else:
        r_e, v_e, C_eb = tr.ecef()
        r, v, C = r_e[j], v_e[j], C_eb[j]
    att = -dcm_to_rotvec(res.C_nb @ np.swapaxes(C, 1, 2))      # C_hat = (I - [phi x]) C
    out = {"t": res.t, "pos": res.r - r, "vel": res.v - v, "att": att,
           "params": res.params - sim.imu.errors.vector[None, :]}
    if "rx_clk_s" in sim.obs.columns:
        kk = np.asarray(sim.obs["k"])
        ks, first = np.unique(kk, return_index=True)
        b = np.asarray(sim.obs["rx_clk_s"])[first] * C_LIGHT
        d = np.asarray(sim.obs["rx_clk_drift"])[first] * C_LIGHT
        out["clock"] = np.stack([res.clk[:, 0] - np.interp(j, ks, b), res.clk[:, 1] - np.interp(j, ks, d)], 1)
    return out


def run(sc: Scenario, seed=None, mode: str | None = None) -> RunResult:
    sim = simulate(sc, seed)
    res, meas = estimate(sim, seed, mode)
    return RunResult(sim, res, compute_errors(sim, res), meas)
