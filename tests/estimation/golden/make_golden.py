"""Generator of the engine's golden outputs (tests/estimation/test_golden.py).

    PYTHONPATH=src python tests/estimation/golden/make_golden.py

Builds small inputs once (the paper flight's first seconds through the pipeline, a
static ZUPT/ZARU/NHC case, loose fixes), stores them *with* the outputs of every case
in ``engine_golden.npz``, so the test re-runs the cases from the stored inputs and
compares bit for bit, whatever later happens to the simulation code. The file was
generated on the code before the engine refactor of issue 23 (commit 28f8076) and is
held against the code after it: regenerate it only for a deliberate change of the
filter's numbers, and say so in the commit.
"""
from __future__ import annotations

import dataclasses
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
GOLDEN = os.path.join(HERE, "engine_golden.npz")

DUR = 4.0          # s of the paper flight (200 Hz IMU)
GNSS_HZ = 5.0


def make_inputs() -> dict:
    """Input arrays of every case (a flat dict of arrays, stored in the golden file)."""
    from deepnav import pipeline as pl
    from deepnav.attitude import rotvec_to_dcm
    from deepnav.earth import dcm_en_ned, geodetic_to_ecef
    from deepnav.ins.strapdown import earth_fixed_increments
    from deepnav.scenarios.config import load_scenario
    inp = {}
    sc = load_scenario("paper")
    for tag, systems, frame in (("g", None, "l"), ("gc", "GC", "l"), ("ge", None, "e")):
        gn = dataclasses.replace(sc.gnss, rate=GNSS_HZ) if systems is None else \
            dataclasses.replace(sc.gnss, rate=GNSS_HZ, systems=systems)
        s = dataclasses.replace(sc, duration=DUR, ballistic=dataclasses.replace(sc.ballistic, duration=DUR), gnss=gn,
                                filter=dataclasses.replace(sc.filter, frame=frame))
        sim = pl.simulate(s, seed=5)
        ep = pl.receiver_epochs(sim)
        if tag == "gc":
            bds = np.array([n[0] == "C" for n in ep.sats])
            ep = dataclasses.replace(ep, pr=ep.pr + np.where(bds[None, :] & ep.ok, 30.0, 0.0))
        init = pl.initial_state(sim, pl.seed_streams(5)["init"], ep)
        fr = sim.truth.frame
        inp[f"{tag}_frame"] = np.array([fr.lat0, fr.lon0, fr.h0, fr.azimuth])
        inp[f"{tag}_T"] = np.array(sim.truth.dt)
        inp[f"{tag}_dth"], inp[f"{tag}_dv"] = sim.imu.dtheta_b, sim.imu.dv_b
        for f in ("idx", "sat_pos", "sat_vel", "pr", "prr", "pr_sigma", "prr_sigma", "ok"):
            inp[f"{tag}_ep_{f}"] = np.asarray(getattr(ep, f))
        inp[f"{tag}_ep_sats"] = np.array(ep.sats, dtype="U4")
        for f in ("C_nb", "v", "r", "cdt", "cddt", "p", "isb", "gsens"):
            inp[f"{tag}_init_{f}"] = np.asarray(getattr(init, f), dtype=float)
        if tag == "g":
            inp["spec_json"] = np.array(json.dumps(dataclasses.asdict(sc.imu)))
        if tag == "ge":
            # ECEF truth at the IMU samples: loose fixes
            r_e, v_e, C_eb = sim.truth.ecef()
            rng = np.random.default_rng(11)
            k = np.arange(20, sim.imu.dtheta_b.shape[0] + 1, 40)
            z = np.concatenate([r_e[k], v_e[k]], 1) + rng.standard_normal((k.size, 6)) * [3, 3, 3, .1, .1, .1]
            A = rng.standard_normal((k.size, 6, 6)) * 0.3
            inp["loose_idx"], inp["loose_z"] = k, z
            inp["loose_sigma"] = np.tile([3.0, 3.0, 3.0, 0.1, 0.1, 0.1], (k.size, 1))
            inp["loose_cov"] = A @ np.swapaxes(A, 1, 2) + np.diag([9.0, 9.0, 9.0, 0.01, 0.01, 0.01])
            # irregular sample intervals around the nominal one (sum preserved to round-off)
            inp["dt_irr"] = sim.truth.dt * (1.0 + 0.02 * np.sin(np.arange(sim.imu.dtheta_b.shape[0]) * 0.37))
    # static case for the constraints (exact increments on the rotating Earth)
    T, n = 0.01, 600
    lat, lon = np.radians(45.0), np.radians(10.0)
    r = np.asarray(geodetic_to_ecef(lat, lon, 100.0), float)
    C_eb = dcm_en_ned(lat, lon) @ rotvec_to_dcm(np.array([0.01, -0.02, 0.7]))
    dth, dv = earth_fixed_increments(r, C_eb, np.full(n, T))
    rng = np.random.default_rng(12)
    inp["st_dth"] = dth + np.array([10.0, -20.0, 30.0]) * 4.84813681109536e-06 * T + rng.standard_normal((n, 3)) * 1e-6
    inp["st_dv"] = dv + 3e-2 * T + rng.standard_normal((n, 3)) * 1e-5
    inp["st_C0"], inp["st_r0"] = C_eb, r
    return inp


def _frame(inp, tag):
    from deepnav.frames import LaunchFrame
    return LaunchFrame(*[float(v) for v in inp[f"{tag}_frame"]])


def _epochs(inp, tag):
    from deepnav.estimation.engine import GnssEpochs
    a = {f: inp[f"{tag}_ep_{f}"] for f in ("idx", "sat_pos", "sat_vel", "pr", "prr", "pr_sigma", "prr_sigma", "ok")}
    return GnssEpochs(**a, sats=tuple(str(s) for s in inp[f"{tag}_ep_sats"]))


def _init(inp, tag):
    from deepnav.estimation.engine import NavInit
    a = {f: inp[f"{tag}_init_{f}"] for f in ("C_nb", "v", "r", "p", "isb", "gsens")}
    return NavInit(**a, cdt=float(inp[f"{tag}_init_cdt"]), cddt=float(inp[f"{tag}_init_cddt"]))


def _spec(inp):
    from deepnav.imu.grades import ImuSpec
    d = json.loads(str(inp["spec_json"]))
    return ImuSpec(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()})


RESULT_FIELDS = ("C_nb", "v", "r", "clk", "params", "x", "sigma", "meas_idx", "innov", "innov_var", "accepted",
                 "nis", "nmeas", "P_final", "P_idx", "P_hist", "isb", "cons_kind", "cons_res", "cons_var",
                 "cons_acc", "gsens", "out_idx", "t")
RECORD_FIELDS = ("C_nb", "v", "r", "clk", "params", "sigma", "meas_idx", "innov", "innov_var", "accepted",
                 "nis", "nmeas", "Pm", "Pp", "Phi", "dx", "ep_C", "ep_v", "ep_r", "ep_clk", "ep_params",
                 "P_final", "ep_isb", "isb", "cons_kind", "cons_res", "cons_acc")


def _fields(res, names):
    out = {}
    for f in names:
        a = getattr(res, f, None)
        if a is not None:
            out[f] = np.asarray(a)
    return out


def run_cases(inp) -> dict:
    """Every golden case from the stored inputs: {case: {field: array}}."""
    from deepnav.estimation.constraints import ConstraintEpochs
    from deepnav.estimation.engine import FilterConfig, FilterSession, LooseEpochs, NavInit, run_filter
    from deepnav.estimation.layout import StateLayout
    from deepnav.estimation.smoother import rts_smooth, run_recording_filter
    from deepnav.estimation.ukf import run_ukf
    spec = _spec(inp)
    fr, T, dth, dv = _frame(inp, "g"), float(inp["g_T"]), inp["g_dth"], inp["g_dv"]
    ep, init = _epochs(inp, "g"), _init(inp, "g")
    L38 = StateLayout.preset("paper38")
    cl = FilterConfig(layout=L38, frame="l", cov_rate_hz=50.0)
    ce = dataclasses.replace(cl, frame="e")
    init_e, ep_e = _init(inp, "ge"), _epochs(inp, "ge")
    assert np.array_equal(inp["ge_dth"], dth) and np.array_equal(inp["ge_dv"], dv)
    out = {}
    out["tight_l"] = _fields(run_filter(fr, dth, dv, T, init, cl, spec, ep), RESULT_FIELDS)
    out["tight_l_openloop"] = _fields(run_filter(fr, dth, dv, T, init, dataclasses.replace(cl, closed_loop=False),
                                                 spec, ep), RESULT_FIELDS)
    out["tight_e_lever_dt"] = _fields(run_filter(None, dth, dv, T, init_e, dataclasses.replace(ce, output_rate_hz=20.0),
                                                 spec, ep_e, dt=inp["dt_irr"], lever_b=(0.3, -0.2, 1.1)),
                                      RESULT_FIELDS)
    # outliers for the robust weighting
    pr = ep.pr.copy()
    pr[3::4, 0] += 40.0
    pr[2::5, 2] -= 25.0
    out["tight_l_huber"] = _fields(run_filter(fr, dth, dv, T, init, dataclasses.replace(cl, huber_k=2.0), spec,
                                              dataclasses.replace(ep, pr=pr)), RESULT_FIELDS)
    lo = LooseEpochs(inp["loose_idx"], inp["loose_z"], sigma=inp["loose_sigma"])
    lc = LooseEpochs(inp["loose_idx"], inp["loose_z"], cov=inp["loose_cov"])
    out["loose_e_sigma"] = _fields(run_filter(None, dth, dv, T, init_e, ce, spec, lo), RESULT_FIELDS)
    out["loose_e_cov_lever"] = _fields(run_filter(None, dth, dv, T, init_e, ce, spec, lc, lever_b=(0.5, 0.1, -0.4)),
                                       RESULT_FIELDS)
    # recording pass (smoother) tight with a lever arm, loose diagonal (kernel mode 3)
    rec = run_recording_filter(None, dth[:400], dv[:400], T, init_e, ce, spec,
                               dataclasses.replace(ep_e, **{f: getattr(ep_e, f)[:10] for f in
                                                          ("idx", "sat_pos", "sat_vel", "pr", "prr", "pr_sigma",
                                                           "prr_sigma", "ok")}), lever_b=(0.3, -0.2, 1.1))
    out["recorded_tight"] = _fields(rec, RECORD_FIELDS)
    sm = rts_smooth(rec)
    out["recorded_tight_smoothed"] = {"r": sm.r, "v": sm.v, "sigma": sm.sigma}
    k8 = inp["loose_idx"] <= 400
    rl = run_recording_filter(None, dth[:400], dv[:400], T, init_e, ce, spec,
                              LooseEpochs(inp["loose_idx"][k8], inp["loose_z"][k8], sigma=inp["loose_sigma"][k8]))
    out["recorded_loose"] = _fields(rl, RECORD_FIELDS)
    # UKF
    out["ukf_l"] = _fields(run_ukf(fr, dth[:400], dv[:400], T, init, cl, spec,
                                   dataclasses.replace(ep, **{f: getattr(ep, f)[:10] for f in
                                                              ("idx", "sat_pos", "sat_vel", "pr", "prr", "pr_sigma",
                                                               "prr_sigma", "ok")})), RESULT_FIELDS)
    # inter-system bias block (GPS + BeiDou, 30 m BeiDou bias), frame 'l'
    Lisb = StateLayout(L38.blocks + ("isb_C",))
    fr2, T2 = _frame(inp, "gc"), float(inp["gc_T"])
    out["tight_isb"] = _fields(run_filter(fr2, inp["gc_dth"], inp["gc_dv"], T2, _init(inp, "gc"),
                                          dataclasses.replace(cl, layout=Lisb, isb_sigma=50.0), spec,
                                          _epochs(inp, "gc")), RESULT_FIELDS)
    # gyro_g_sens block
    Lgg = StateLayout(("pos", "vel", "att", "accel_bias", "accel_sf", "accel_mis", "accel_k2", "gyro_drift",
                       "gyro_sf", "gyro_mis", "gyro_g_sens", "clock"))
    out["tight_gg"] = _fields(run_filter(fr, dth, dv, T, init, dataclasses.replace(cl, layout=Lgg), spec, ep),
                              RESULT_FIELDS)
    # chunked session (deep coupling drives the engine this way)
    ses = FilterSession(fr, dth, dv, T, init, cl, spec)
    half = int(ep.idx.size // 2)
    e1 = dataclasses.replace(ep, **{f: getattr(ep, f)[:half] for f in
                                    ("idx", "sat_pos", "sat_vel", "pr", "prr", "pr_sigma", "prr_sigma", "ok")})
    e2 = dataclasses.replace(ep, **{f: getattr(ep, f)[half:] for f in
                                    ("idx", "sat_pos", "sat_vel", "pr", "prr", "pr_sigma", "prr_sigma", "ok")})
    ses.advance(int(ep.idx[half - 1]) + 3, e1)
    ses.advance(ses.N, e2)
    out["tight_l_chunked"] = _fields(ses.result(), RESULT_FIELDS)
    # constraints: static, ZUPT + ZARU every 10 samples, NHC every 7
    Lst = StateLayout(("pos", "vel", "att", "accel_bias", "gyro_drift"))
    cst = FilterConfig(layout=Lst, frame="e", cov_rate_hz=100.0, att_sigma=(1e-3, 1e-3, 1e-2), vel_sigma=0.01)
    n = inp["st_dth"].shape[0]
    f1 = np.zeros(n + 1, bool)
    f1[10::10] = True
    f2 = np.zeros(n + 1, bool)
    f2[7::7] = True
    cons = ConstraintEpochs.from_flags(zupt=f1, zaru=f1, nhc=f2)
    sinit = NavInit(inp["st_C0"], np.zeros(3), inp["st_r0"])
    out["constrained"] = _fields(run_filter(None, inp["st_dth"], inp["st_dv"], 0.01, sinit, cst, spec, None,
                                            constraints=cons), RESULT_FIELDS)
    # constraints merged with loose fixes and recorded
    nr = 200
    lk = np.arange(25, nr + 1, 50)
    rng = np.random.default_rng(13)
    zl = np.concatenate([np.tile(inp["st_r0"], (lk.size, 1)), np.zeros((lk.size, 3))], 1) \
        + rng.standard_normal((lk.size, 6)) * [1, 1, 1, .05, .05, .05]
    cr = ConstraintEpochs.from_flags(zupt=f1[:nr + 1], zaru=f1[:nr + 1], nhc=f2[:nr + 1])
    rc = run_recording_filter(None, inp["st_dth"][:nr], inp["st_dv"][:nr], 0.01, sinit, cst, spec,
                              LooseEpochs(lk, zl, sigma=np.tile([1.0, 1, 1, .05, .05, .05], (lk.size, 1))),
                              constraints=cr)
    out["constrained_recorded"] = _fields(rc, RECORD_FIELDS)
    return out


def flatten(inp, out) -> dict:
    d = {f"in__{k}": v for k, v in inp.items()}
    for c, fs in out.items():
        for f, a in fs.items():
            d[f"out__{c}__{f}"] = a
    return d


def split(d):
    inp = {k[4:]: d[k] for k in d.files if k.startswith("in__")}
    out = {}
    for k in d.files:
        if k.startswith("out__"):
            _, c, f = k.split("__")
            out.setdefault(c, {})[f] = d[k]
    return inp, out


def main():
    inp = make_inputs()
    out = run_cases(inp)
    np.savez_compressed(GOLDEN, **flatten(inp, out))
    print(f"{GOLDEN}: {os.path.getsize(GOLDEN) / 1e6:.2f} MB, {len(out)} cases, "
          f"{sum(len(v) for v in out.values())} arrays")


if __name__ == "__main__":
    sys.exit(main())
