"""deepnav vs pyins (PyPI ``python-ins``, MIT) on equal work, side by side (not a test).

    /tmp/pyinsvenv/bin/python benchmarks/bench_vs_pyins.py [--duration 600] [--rate 100]
        [--filter-duration 120] [--gnss-rate 1] [--time-step 0.1] [--repeat 5] [--repeat-filter 2]

Needs a Python environment with both packages (pyins only *called*; nothing copied).

Common input (generated once, untimed): pyins's ``sim.generate_sine_velocity_motion``
(``sensor_type='increment'``: raw angle/velocity increments, the first sample repeated
by pyins's convention), at ``--rate`` Hz over ``--duration`` s, at 58 N / 56 E, 1000 m.

(a) Strapdown, error-free increments. Both libraries get the *same raw increments*:
    pyins needs them pre-processed by ``strapdown.compute_increments_from_imu`` (its
    coning/sculling, vectorized numpy, timed separately) and then integrates with
    ``Integrator.integrate`` (numba kernel in lat/lon/alt + NED velocity + C_nb, plus the
    pandas trajectory it builds: roll/pitch/heading of every sample, concat); deepnav's
    ``strapdown_e`` (ECEF, quaternion) does coning/sculling inside its kernel. Also timed:
    the two bare numba kernels (``pyins._numba_integrate.integrate`` on preallocated
    arrays, ``deepnav.ins._kernels.run_e`` or ``run_nav(1, ...)``). Final position error against the truth is
    printed for both (different gravity models: pyins's closed-form normal gravity, with
    which the IMU was generated, vs deepnav's J2..J6 gravitation + centrifugal).

(b) Closed-loop (feedback) EKF on the first ``--filter-duration`` s of the same motion
    (pyins's filter is a Python loop, ~35 ms per step: 600 s would take minutes per
    run), same erroneous increments (pyins ``inertial_sensor``
    errors: bias, full 3x3 scale/misalignment, white noise, drawn from the filters' own
    prior), same initial state (one ``sim.perturb_pva``), same measurements (one draw of
    ``sim.generate_position_measurements`` + ``generate_ned_velocity_measurements`` at
    ``--gnss-rate`` Hz), same covariance propagation interval (``--time-step``).

    pyins  ``filters.run_feedback_filter``: 9 INS states (modified phi-angle model:
           position, velocity in the platform frame, attitude) + gyro (3 bias + 9 scale/
           misalignment) + accelerometer (3 + 9) = 33 states; ``measurements.Position``
           and ``NedVelocity``, each a 3-vector Kalman update; propagation by van Loan's
           matrix exponential (66 x 66 ``expm``) every ``time_step``.
    deepnav ``engine.run_filter``, frame 'e', layout pos, vel, att, accel_bias, accel_sf,
           accel_mis, gyro_drift, gyro_sf, gyro_mis = 33 states (ECEF position and
           velocity errors, attitude phi in ECEF, the same 3 + 9 per triad), fed
           ``LooseEpochs`` of the same fixes (converted to ECEF; sigma per component)
           as 6 scalars in one batch update; covariance with ``Phi = I + F T``:
           ``P + T(FP + PF^T) + T^2 FPF^T + Q T`` with sparse F, at 1/time_step Hz;
           chi-square gate off (pyins has none). P0: the same sigmas (attitude rotated
           from NED to ECEF).

    Timed: the whole filter call, best of ``--repeat-filter`` (deepnav warmed on 2 s
    first; pyins's numba integrator is warmed by part (a)). Per-step time = wall time /
    number of covariance propagation steps (each step includes its share of strapdown
    and measurement updates). A micro-benchmark times one propagation of each library on
    its own 33-state P (pyins ``filters._compute_error_propagation_matrices`` + ``Phi P
    Phi^T + Qd``; deepnav ``build_F`` + ``propagate_cov``) from Python. Final position /
    velocity / attitude errors of both are printed to show that they do the same job.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np


def best_of(fn, repeat):
    ts, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), ts, out


DEG = np.pi / 180
DPH = DEG / 3600            # deg/h in rad/s


def make_motion(duration, rate):
    from pyins import sim
    dt = 1.0 / rate
    traj, imu = sim.generate_sine_velocity_motion(
        dt, duration + dt, [58.0, 56.0, 1000.0], [10.0, 10.0, 0.5],
        velocity_change_amplitude=[5.0, -5.0, 0.5], velocity_change_period=60.0,
        sensor_type="increment")
    return traj, imu


def ecef_state(pva):
    """deepnav ECEF initial state (C_eb, v_e, r_e) and C_en from a pyins Pva row."""
    from pyins import transform

    from deepnav.earth import dcm_en_ned, geodetic_to_ecef
    lat, lon, alt = pva["lat"] * DEG, pva["lon"] * DEG, pva["alt"]
    C_en = dcm_en_ned(lat, lon)
    C_nb = transform.mat_from_rph(pva[["roll", "pitch", "heading"]].to_numpy(float))
    v_n = pva[["VN", "VE", "VD"]].to_numpy(float)
    return C_en @ C_nb, C_en @ v_n, geodetic_to_ecef(lat, lon, alt), C_en


def raw_increments(imu):
    from pyins.util import ACCEL_COLS, GYRO_COLS
    return (np.ascontiguousarray(imu[GYRO_COLS].to_numpy(float)[1:]),
            np.ascontiguousarray(imu[ACCEL_COLS].to_numpy(float)[1:]))


def strapdown(traj, imu, repeat):
    from pyins import strapdown as ps
    from pyins import transform
    from pyins._numba_integrate import integrate as pyins_kernel

    from deepnav.earth import geodetic_to_ecef
    from deepnav.ins import _kernels as DK
    from deepnav.ins import strapdown as ds
    out = {}
    dth, dv = raw_increments(imu)
    T = float(imu.index[1] - imu.index[0])
    n = dth.shape[0]
    out["n"] = n
    pva0 = traj.iloc[0]

    inc_fn = lambda: ps.compute_increments_from_imu(imu, "increment")
    inc = inc_fn()
    out["py_inc_s"], _, _ = best_of(inc_fn, repeat)

    def py_int():
        it = ps.Integrator(pva0)
        it.integrate(inc)
        return it
    it = py_int()                                        # warm (numba JIT, not cached)
    out["py_int_s"], out["py_int_all"], it = best_of(py_int, repeat)
    d = transform.compute_lla_difference(it.trajectory.iloc[-1][["lat", "lon", "alt"]],
                                         traj.iloc[-1][["lat", "lon", "alt"]])
    out["py_dr"] = float(np.linalg.norm(d))

    # bare pyins kernel on preallocated arrays
    lla = np.empty((n + 1, 3))
    vel = np.empty((n + 1, 3))
    mat = np.empty((n + 1, 3, 3))
    theta = np.ascontiguousarray(inc[["theta_x", "theta_y", "theta_z"]])
    dvc = np.ascontiguousarray(inc[["dv_x", "dv_y", "dv_z"]])
    dts = np.asarray(inc.dt, float)

    def py_k():
        lla[0] = pva0[["lat", "lon", "alt"]].to_numpy(float)
        vel[0] = pva0[["VN", "VE", "VD"]].to_numpy(float)
        mat[0] = transform.mat_from_rph(pva0[["roll", "pitch", "heading"]].to_numpy(float))
        pyins_kernel(dts, lla, vel, mat, theta, dvc, 0, True)
    py_k()
    out["py_kern_s"], _, _ = best_of(py_k, repeat)

    C_eb, v_e, r_e, _ = ecef_state(pva0)
    dn = lambda: ds.strapdown_e(C_eb, v_e, r_e, dth, dv, T)
    dn()
    out["dn_s"], out["dn_all"], nav = best_of(dn, repeat)
    last = traj.iloc[-1]
    r_true = geodetic_to_ecef(last["lat"] * DEG, last["lon"] * DEG, last["alt"])
    out["dn_dr"] = float(np.linalg.norm(nav.r[-1] - r_true))
    q0 = ds._q0(C_eb)
    qo, vo, ro = np.empty((n + 1, 4)), np.empty((n + 1, 3)), np.empty((n + 1, 3))
    ca = ds.compensation_arrays(None)
    if hasattr(DK, "run_e"):
        dk = lambda: DK.run_e(q0, v_e.copy(), r_e.copy(), dth, dv, T, *ca, qo, vo, ro)
    else:                                                # merged l/e kernel (frame_id 1 = ECEF)
        dk = lambda: DK.run_nav(1, q0, v_e.copy(), r_e.copy(), dth, dv, T, np.zeros(3), np.eye(3), *ca,
                                qo, vo, ro)
    dk()
    out["dn_kern_s"], _, _ = best_of(dk, repeat)
    return out


def filters(traj, imu, args):
    from pyins import filters as pf
    from pyins import inertial_sensor, sim
    from pyins import measurements as pm
    from pyins import strapdown as ps

    from deepnav.earth import dcm_en_ned, geodetic_to_ecef
    from deepnav.estimation import engine as E
    from deepnav.estimation.layout import StateLayout
    from deepnav.imu.grades import ImuSpec

    rng = np.random.RandomState(7)
    # IMU error prior (1-sigma), shared by the error simulation and both filters
    g_bias, g_noise, g_sm = 1.0 * DPH, 0.01 * DEG / 60, 1e-4        # 1 deg/h, 0.01 deg/sqrt(h), 100 ppm
    a_bias, a_noise, a_sm = 1e-3 * 9.81, 2e-4, 1e-4                  # 1 mg, 0.2 mm/s/sqrt(s), 100 ppm
    pos_sd, vel_sd, level_sd, az_sd = 5.0, 0.2, 0.05, 0.5            # m, m/s, deg, deg
    gnss_pos_sd, gnss_vel_sd = 2.0, 0.1
    gm = lambda: inertial_sensor.EstimationModel(bias_sd=g_bias, noise=g_noise, scale_misal_sd=g_sm * np.ones((3, 3)))
    am = lambda: inertial_sensor.EstimationModel(bias_sd=a_bias, noise=a_noise, scale_misal_sd=a_sm * np.ones((3, 3)))
    gp = inertial_sensor.Parameters.from_EstimationModel(gm(), rng)
    ap = inertial_sensor.Parameters.from_EstimationModel(am(), rng)
    imu_m = inertial_sensor.apply_imu_parameters(imu, "increment", gp, ap)
    inc_m = ps.compute_increments_from_imu(imu_m, "increment")
    dth, dv = raw_increments(imu_m)
    T = float(imu.index[1] - imu.index[0])
    N = dth.shape[0]
    step = round(1.0 / (args.gnss_rate * T))
    gtraj = traj.iloc[step::step]
    pos_meas = sim.generate_position_measurements(gtraj, gnss_pos_sd, rng)
    vel_meas = sim.generate_ned_velocity_measurements(gtraj, gnss_vel_sd, rng)
    pva0 = sim.perturb_pva(traj.iloc[0], sim.generate_pva_error(pos_sd, vel_sd, level_sd, az_sd, rng))
    out = {"N": N, "n_meas": len(gtraj), "gnss_hz": args.gnss_rate, "time_step": args.time_step, "imu_hz": 1 / T}

    def run_pyins():
        return pf.run_feedback_filter(pva0, pos_sd, vel_sd, level_sd, az_sd, inc_m, gm(), am(),
                                      [pm.Position(pos_meas, gnss_pos_sd), pm.NedVelocity(vel_meas, gnss_vel_sd)],
                                      time_step=args.time_step)
    out["py_s"], out["py_all"], pr = best_of(run_pyins, args.repeat_filter)
    out["py_steps"] = len(pr.gyro)
    out["py_states"] = 9 + gm().n_states + am().n_states

    # deepnav: the same data in ECEF
    layout = StateLayout(("pos", "vel", "att", "accel_bias", "accel_sf", "accel_mis",
                          "gyro_drift", "gyro_sf", "gyro_mis"))
    spec = ImuSpec(accel_bias=3 * a_bias, accel_sf=3 * a_sm, accel_misalign=3 * a_sm, accel_k2=0.0,
                   gyro_drift=3 * g_bias, gyro_sf=3 * g_sm, gyro_misalign=3 * g_sm,
                   arw=g_noise, vrw=a_noise, rate_hz=1 / T)
    cfg = E.FilterConfig(layout=layout, frame="e", closed_loop=True, gate=0.0, cov_rate_hz=1.0 / args.time_step,
                         pos_sigma=pos_sd, vel_sigma=vel_sd, att_sigma=(level_sd * DEG,) * 3)
    C_eb, v_e, r_e, C_en0 = ecef_state(pva0)
    P0 = E.initial_covariance(cfg, spec)
    P0[layout.att, layout.att] = C_en0 @ np.diag(np.array([level_sd, level_sd, az_sd]) ** 2 * DEG ** 2) @ C_en0.T
    lat, lon = pos_meas["lat"].to_numpy() * DEG, pos_meas["lon"].to_numpy() * DEG
    r_m = geodetic_to_ecef(lat, lon, pos_meas["alt"].to_numpy())
    v_m = np.einsum("kij,kj->ki", dcm_en_ned(lat, lon), vel_meas[["VN", "VE", "VD"]].to_numpy(float))
    idx = np.arange(step, N + 1, step, dtype=np.int64)[: len(gtraj)]
    sig = np.tile([gnss_pos_sd] * 3 + [gnss_vel_sd] * 3, (idx.size, 1)).astype(float)
    loose = E.LooseEpochs(idx, np.ascontiguousarray(np.hstack([r_m, v_m])), sigma=sig)
    init = E.NavInit(C_eb, v_e, r_e)
    # warm-up (numba cache load / compile) on 2 s
    k2 = round(2.0 / T)
    E.run_filter(None, dth[:k2], dv[:k2], T, init, cfg, spec, E.LooseEpochs(idx[idx <= k2], loose.z[idx <= k2],
                                                                            sigma=sig[idx <= k2]), P0=P0)
    run_dn = lambda: E.run_filter(None, dth, dv, T, init, cfg, spec, loose, P0=P0)
    out["dn_s"], out["dn_all"], dr = best_of(run_dn, max(args.repeat_filter, 3))
    ses = E.FilterSession(None, dth, dv, T, init, cfg, spec, P0)
    out["dn_steps"] = int(np.ceil(N / ses.cov_steps))
    out["dn_states"] = layout.n
    out["dn_nmeas"] = int(dr.nmeas.sum())

    # accuracy at the end (both against the same truth)
    from pyins import transform
    last_t = traj.index[-1]
    tp = pr.trajectory.iloc[-1]
    tt = traj.loc[last_t]
    out["py_dr"] = float(np.linalg.norm(transform.compute_lla_difference(tp[["lat", "lon", "alt"]],
                                                                          tt[["lat", "lon", "alt"]])))
    out["py_dv"] = float(np.linalg.norm(tp[["VN", "VE", "VD"]].to_numpy(float) - tt[["VN", "VE", "VD"]].to_numpy(float)))
    dh = (tp["heading"] - tt["heading"] + 180) % 360 - 180
    out["py_dhead_deg"] = float(dh)
    Ceb_t, ve_t, re_t, _ = ecef_state(tt)
    out["dn_dr"] = float(np.linalg.norm(dr.r[-1] - re_t))
    out["dn_dv"] = float(np.linalg.norm(dr.v[-1] - ve_t))
    from deepnav.attitude import dcm_to_rotvec
    phi = -dcm_to_rotvec(dr.C_nb[-1] @ Ceb_t.T)
    out["dn_dhead_deg"] = float(-(C_en0.T @ phi)[2] / DEG)         # down component ~ heading error
    out["gyro_bias_true"] = gp.bias
    out["py_gyro_bias"] = np.array([pr.gyro.iloc[-1][f"bias_{a}"] for a in "xyz"])
    out["dn_gyro_bias"] = dr.params[-1, 15:18]
    out["accel_bias_true"] = ap.bias
    out["py_accel_bias"] = np.array([pr.accel.iloc[-1][f"bias_{a}"] for a in "xyz"])
    out["dn_accel_bias"] = dr.params[-1, 0:3]

    # one covariance propagation of each, from Python, on its own 33-state P
    from pyins.error_model import InsErrorModel
    em, g1, a1 = InsErrorModel(True), gm(), am()
    P_py = pf._initialize_covariance(pva0, pos_sd, vel_sd, level_sd, az_sd, em, g1, a1)
    pva_avg = traj.iloc[N // 2]
    wb = inc_m.iloc[N // 2][["theta_x", "theta_y", "theta_z"]] / T
    fb = inc_m.iloc[N // 2][["dv_x", "dv_y", "dv_z"]] / T

    def py_prop():
        Phi, Qd = pf._compute_error_propagation_matrices(pva_avg, wb, fb, args.time_step, em, g1, a1)
        return Phi @ P_py @ Phi.T + Qd
    py_prop()
    nrep = 200
    t, _, _ = best_of(lambda: [py_prop() for _ in range(nrep)], 3)
    out["py_prop_us"] = t / nrep * 1e6
    from deepnav.estimation import _kernels as K
    from deepnav.estimation.error_model import build_F, sparsity_pattern
    from deepnav.frames import W_IE_E
    ptr, cols = sparsity_pattern(layout, "e")
    Pd = P0.copy()
    FP, tmp = np.zeros_like(Pd), np.zeros_like(Pd)
    qd = E.process_noise(cfg, spec)[0] * args.time_step
    Cm, _vm, rm, _ = ecef_state(pva_avg)
    wbn, fbn = wb.to_numpy(float), fb.to_numpy(float)

    def dn_prop():
        F = build_F(layout, "e", Cm, fbn, wbn, rm, W_IE_E)
        K.propagate_cov(Pd, F, ptr, cols, args.time_step, qd, FP, tmp)
    dn_prop()
    nrep = 2000
    t, _, _ = best_of(lambda: [dn_prop() for _ in range(nrep)], 3)
    out["dn_prop_us"] = t / nrep * 1e6
    F = build_F(layout, "e", Cm, fbn, wbn, rm, W_IE_E)
    t, _, _ = best_of(lambda: [K.propagate_cov(Pd, F, ptr, cols, args.time_step, qd, FP, tmp) for _ in range(nrep)], 3)
    out["dn_prop_only_us"] = t / nrep * 1e6
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--rate", type=float, default=100.0, help="IMU rate, Hz")
    ap.add_argument("--gnss-rate", type=float, default=1.0)
    ap.add_argument("--time-step", type=float, default=0.1, help="covariance propagation interval, s")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--repeat-filter", type=int, default=2)
    ap.add_argument("--filter-duration", type=float, default=120.0,
                    help="s of the same motion given to both filters (pyins needs ~35 ms per step)")
    ap.add_argument("--skip-filter", action="store_true")
    a = ap.parse_args(argv)
    from importlib.metadata import version
    la = lambda x: "/".join(f"{v:.2f}" for v in x)
    l0 = os.getloadavg()
    t0 = time.perf_counter()
    traj, imu = make_motion(a.duration, a.rate)
    print(f"python-ins {version('python-ins')}, deepnav {version('deepnav')}; motion: sine velocity, {a.duration:.0f} s at "
          f"{a.rate:.0f} Hz, generated by pyins.sim in {time.perf_counter() - t0:.1f} s (untimed); "
          f"load avg at start {la(l0)}")
    s = strapdown(traj, imu, a.repeat)
    n = s["n"]
    print(f"(a) strapdown, {n} increments, best of {a.repeat}:")
    print(f"  pyins   compute_increments_from_imu {s['py_inc_s'] * 1e3:8.1f} ms   (coning/sculling, numpy)")
    print(f"  pyins   Integrator.integrate       {s['py_int_s'] * 1e3:8.1f} ms -> {n / s['py_int_s'] / 1e6:6.2f} M/s "
          f"(+ increments: {n / (s['py_int_s'] + s['py_inc_s']) / 1e6:.2f} M/s); final |dr| {s['py_dr']:.3g} m")
    print(f"  pyins   numba kernel only          {s['py_kern_s'] * 1e3:8.1f} ms -> {n / s['py_kern_s'] / 1e6:6.2f} M/s")
    print(f"  deepnav strapdown_e                {s['dn_s'] * 1e3:8.1f} ms -> {n / s['dn_s'] / 1e6:6.2f} M/s "
          f"(coning/sculling included); final |dr| {s['dn_dr']:.3g} m")
    print(f"  deepnav numba kernel only          {s['dn_kern_s'] * 1e3:8.1f} ms -> {n / s['dn_kern_s'] / 1e6:6.2f} M/s")
    print(f"  load avg {la(os.getloadavg())}")
    if a.skip_filter:
        return
    nf = round(a.filter_duration * a.rate)
    f = filters(traj.iloc[: nf + 1], imu.iloc[: nf + 1], a)
    print(f"(b) feedback EKF, {f['N']} IMU samples ({f['imu_hz']:.0f} Hz), {f['n_meas']} position+velocity fixes "
          f"({f['gnss_hz']:g} Hz), covariance every {f['time_step']:g} s:")
    print(f"  pyins   run_feedback_filter  {f['py_states']} states: best {f['py_s']:.2f} s "
          f"(all {', '.join(f'{t:.2f}' for t in f['py_all'])}); {f['py_steps']} steps -> "
          f"{f['py_s'] / f['py_steps'] * 1e6:.0f} us/step; real-time {f['N'] / f['imu_hz'] / f['py_s']:.0f}x")
    print(f"  deepnav run_filter ('e')     {f['dn_states']} states: best {f['dn_s']:.3f} s "
          f"(all {', '.join(f'{t:.3f}' for t in f['dn_all'])}); {f['dn_steps']} steps -> "
          f"{f['dn_s'] / f['dn_steps'] * 1e6:.0f} us/step; real-time {f['N'] / f['imu_hz'] / f['dn_s']:.0f}x; "
          f"{f['dn_nmeas']} scalars")
    print(f"  speed ratio (pyins / deepnav wall time): {f['py_s'] / f['dn_s']:.0f}x")
    print(f"  one covariance propagation from Python, 33 states: pyins (F, G, expm 66x66, Phi P Phi^T) "
          f"{f['py_prop_us']:.0f} us; deepnav build_F + propagate_cov {f['dn_prop_us']:.1f} us "
          f"(propagate_cov alone {f['dn_prop_only_us']:.1f} us)")
    print(f"  final errors  pyins: |dr| {f['py_dr']:.2f} m, |dv| {f['py_dv']:.3f} m/s, heading {f['py_dhead_deg'] * 60:.2f}'; "
          f"deepnav: |dr| {f['dn_dr']:.2f} m, |dv| {f['dn_dv']:.3f} m/s, heading {f['dn_dhead_deg'] * 60:.2f}'")
    fmt = lambda v, k: "[" + ", ".join(f"{x * k:+.3f}" for x in v) + "]"
    print(f"  gyro bias (deg/h)  true {fmt(f['gyro_bias_true'], 1 / DPH)}  pyins {fmt(f['py_gyro_bias'], 1 / DPH)}  "
          f"deepnav {fmt(f['dn_gyro_bias'], 1 / DPH)}")
    print(f"  accel bias (mg)    true {fmt(f['accel_bias_true'], 1 / 9.81e-3)}  pyins {fmt(f['py_accel_bias'], 1 / 9.81e-3)}  "
          f"deepnav {fmt(f['dn_accel_bias'], 1 / 9.81e-3)}")
    print(f"  load avg {la(os.getloadavg())}")


if __name__ == "__main__":
    main()
