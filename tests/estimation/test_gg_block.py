"""The optional filter block ``gyro_g_sens`` (g-dependent gyro bias G_g, 9 states).

Truth model (imu.model): ``dtheta_m = dtheta + d T + (E + N) dtheta + G_g dv``; filter:
residual ``eps_G = G_g - G_g_hat``, rate error ``eps_G f``, ``d(phi)/dt = -C J_G eps_G``
(error_model.py), closed-loop ``G_g_hat += eps_G`` and raw-rate correction
``dtheta_m - G_g_hat dv_c`` (_kernels.run_filter).

Checks: (1) the F columns of the new states against finite differences of the truth
model and the propagated error against the nonlinear INS; (2) the engine's compensation
with the true G_g reproduces the error-free strapdown; (3) a tight-coupling simulation
with Groves' Demo 7 G_g on a manoeuvring path: the block estimates G_g within 3 sigma,
the NEES is in its chi-square band over the seeds, and the filter without the block is
far worse; (4) default layouts are unchanged, the UKF refuses the block naming it.
"""
import dataclasses

import numpy as np
import pytest

from deepnav.attitude import dcm_to_rotvec, rotvec_to_dcm
from deepnav.estimation.engine import FilterConfig, NavInit, run_filter
from deepnav.estimation.error_model import build_F, sparsity_pattern
from deepnav.estimation.layout import BLOCKS, LAYOUT_PRESETS, StateLayout
from deepnav.frames import W_IE_E
from deepnav.imu import apply_errors
from deepnav.imu.model import ImuErrors
from deepnav.ins import strapdown_e, strapdown_l

DPHG = np.pi / 180 / 3600 / 9.80665          # 1 deg/h/g in rad/s per m/s^2
G_GROVES = np.array([[90, -110, -60], [-50, 190, -160], [30, 110, -130]]) * DPHG
LGG = StateLayout(("pos", "vel", "att", "accel_bias", "accel_sf", "accel_mis", "accel_k2", "gyro_drift",
                   "gyro_sf", "gyro_mis", "gyro_g_sens", "clock"))


def test_F_columns_of_the_G_states_by_finite_difference(rng):
    """Column (a, b) of F is minus the nav-frame derivative of the compensated rate with
    respect to G_ab (truth G_ab = h, estimate 0), and the G states do not touch velocity."""
    C = rotvec_to_dcm(rng.standard_normal(3))
    f = np.array([30.0, -5.0, 12.0])
    w = np.array([0.3, -0.1, 0.2])
    T = 0.005
    F = build_F(LGG, "e", C, f, w, np.array([6.4e6, 1e5, 2e5]), W_IE_E)
    sl = LGG.gyro_g_sens
    for j, s in enumerate(range(sl.start, sl.stop)):
        h = 1e-7
        G = np.zeros(9); G[j] = h
        err = dataclasses.replace(ImuErrors.zeros(), G=G.reshape(3, 3))
        dth_m, _ = apply_errors(err, (w * T)[None], (f * T)[None], T)
        dwn = -C @ ((dth_m[0] - w * T) / T) / h
        assert np.allclose(F[LGG.att, s], dwn, rtol=1e-6, atol=1e-12), j
        assert np.all(F[LGG.vel, s] == 0) and np.all(F[LGG.pos, s] == 0)
        assert np.count_nonzero(F[:, s]) == 3
    # the G rows stay zero (random constants) and the other columns are those of paper38
    assert np.all(F[sl] == 0)
    L38 = StateLayout.preset("paper38")
    keep = [i for i in range(LGG.n) if not (sl.start <= i < sl.stop)]
    F38 = build_F(L38, "e", C, f, w, np.array([6.4e6, 1e5, 2e5]), W_IE_E)
    assert np.array_equal(F[np.ix_(keep, keep)], F38)


@pytest.mark.parametrize("frame", ["l", "e"])
def test_G_propagation_matches_nonlinear_ins(ballistic, rng, frame):
    """Over 10 s of boost (specific force up to tens of m/s^2 along x), Phi x0 with a G_g
    residual (and the other instrument errors) equals the nonlinear INS difference."""
    tr = ballistic
    k0, n = 10000, 2000
    T = tr.dt
    x0 = np.zeros(LGG.n)
    x0[LGG.pos] = rng.standard_normal(3) * 10.0
    x0[LGG.vel] = rng.standard_normal(3) * 0.1
    x0[LGG.att] = rng.standard_normal(3) * 2e-4
    p = np.concatenate([rng.standard_normal(3) * 2e-3, rng.standard_normal(3) * 2e-4,
                        rng.standard_normal(6) * 2e-4, rng.standard_normal(3) * 2e-6,
                        rng.standard_normal(3) * 2e-5, rng.standard_normal(3) * 2e-4,
                        rng.standard_normal(6) * 2e-4])
    G = rng.standard_normal(9) * 5e-6                  # ~100 deg/h/g
    x0[LGG.param_index] = p
    x0[LGG.gyro_g_sens] = G
    err = dataclasses.replace(ImuErrors.from_vector(p), G=G.reshape(3, 3))
    dth_t, dv_t = tr.dtheta_b[k0:k0 + n], tr.dv_b[k0:k0 + n]
    dth_m, dv_m = apply_errors(err, dth_t, dv_t, T)
    if frame == "l":
        r0, v0, C0 = tr.r_l[k0], tr.v_l[k0], tr.C_lb[k0]
        run = lambda C, v, r, a, b: strapdown_l(tr.frame, C, v, r, a, b, T)
        r_c0, w = tr.frame.r0_l, np.zeros(3)
    else:
        r_e, v_e, C_eb = tr.ecef()
        r0, v0, C0 = r_e[k0], v_e[k0], C_eb[k0]
        run = lambda C, v, r, a, b: strapdown_e(C, v, r, a, b, T)
        r_c0, w = np.zeros(3), W_IE_E
    nom = run(C0, v0, r0, dth_t, dv_t)
    per = run(rotvec_to_dcm(-x0[LGG.att]) @ C0, v0 + x0[LGG.vel], r0 + x0[LGG.pos], dth_m, dv_m)
    # the G_g contribution alone is a sizeable part of the attitude error
    err0 = ImuErrors.from_vector(p)
    per0 = run(rotvec_to_dcm(-x0[LGG.att]) @ C0, v0 + x0[LGG.vel], r0 + x0[LGG.pos],
               *apply_errors(err0, dth_t, dv_t, T))
    Phi = np.eye(LGG.n)
    for k in range(n):
        F = build_F(LGG, frame, nom.C[k], dv_t[k] / T, dth_t[k] / T, r_c0 + nom.r[k], w)
        Phi = (np.eye(LGG.n) + F * T) @ Phi
    x_lin = Phi @ x0
    phi = -dcm_to_rotvec(per.C[-1] @ nom.C[-1].T)
    phi0 = -dcm_to_rotvec(per0.C[-1] @ nom.C[-1].T)
    assert np.linalg.norm(phi - phi0) > 0.2 * np.linalg.norm(phi)
    for name, act, lin in (("pos", per.r[-1] - nom.r[-1], x_lin[LGG.pos]),
                           ("vel", per.v[-1] - nom.v[-1], x_lin[LGG.vel]), ("att", phi, x_lin[LGG.att])):
        assert np.linalg.norm(act - lin) < 5e-3 * np.linalg.norm(act), (name, act, lin)


def test_engine_compensation_with_the_true_G_reproduces_the_clean_strapdown(ballistic):
    """IMU corrupted by G_g only; the engine (no measurements) with G_g_hat = G_g follows
    the strapdown of the true increments, with G_g_hat = 0 it drifts away."""
    tr = ballistic
    k0, n = 10000, 2000
    dth_t, dv_t = tr.dtheta_b[k0:k0 + n], tr.dv_b[k0:k0 + n]
    err = dataclasses.replace(ImuErrors.zeros(), G=G_GROVES)
    dth_m, dv_m = apply_errors(err, dth_t, dv_t, tr.dt)
    cfg = FilterConfig(layout=StateLayout(("pos", "vel", "att", "gyro_g_sens")), frame="l")
    init = NavInit(tr.C_lb[k0], tr.v_l[k0], tr.r_l[k0])
    clean = run_filter(tr.frame, dth_t, dv_t, tr.dt, init, cfg, None, None)
    comp = run_filter(tr.frame, dth_m, dv_m, tr.dt, dataclasses.replace(init, gsens=G_GROVES.ravel()), cfg,
                      None, None)
    raw = run_filter(tr.frame, dth_m, dv_m, tr.dt, init, cfg, None, None)
    d_comp = np.abs(comp.r - clean.r).max()
    d_raw = np.abs(raw.r - clean.r).max()
    assert d_raw > 1e3 * max(d_comp, 1e-6), (d_comp, d_raw)
    assert d_comp < 1e-3                                  # m over 10 s of boost
    assert np.allclose(comp.gsens, G_GROVES[None])       # output: the compensation in use


def test_default_layouts_unchanged_and_block_in_no_preset():
    for name in LAYOUT_PRESETS:
        L = StateLayout.preset(name)
        assert "gyro_g_sens" not in L
        assert np.all(L.instrument_index[27:] == -1)
        assert np.array_equal(L.instrument_index[:27], L.param_index)
    L38 = StateLayout.preset("paper38")
    assert L38.n == 38 and L38.param_index.shape == (27,)
    assert len(BLOCKS["gyro_g_sens"]) == 9 and BLOCKS["gyro_g_sens"][1] == "gg_xy"
    assert np.array_equal(LGG.instrument_index[27:], np.arange(LGG.gyro_g_sens.start, LGG.gyro_g_sens.stop))
    # the sparsity pattern of F covers the new columns
    ptr, cols = sparsity_pattern(LGG, "e")
    i = LGG.att.start
    assert set(range(LGG.gyro_g_sens.start, LGG.gyro_g_sens.stop)) <= set(cols[ptr[i]:ptr[i + 1]].tolist())


def test_config_keys_of_the_block():
    with pytest.raises(ValueError, match="gyro_g_sens_sigma"):
        FilterConfig(gyro_g_sens_sigma=0.0)
    with pytest.raises(ValueError, match="gyro_g_sens_rw"):
        FilterConfig(gyro_g_sens_rw=-1.0)
    from deepnav.estimation.engine import initial_covariance, process_noise
    cfg = FilterConfig(layout=LGG, gyro_g_sens_sigma=3e-5, gyro_g_sens_rw=1e-14)
    P = initial_covariance(cfg, None)
    q, _ = process_noise(cfg, None)
    assert np.allclose(np.diag(P)[LGG.gyro_g_sens], 9e-10) and np.allclose(q[LGG.gyro_g_sens], 1e-14)


def test_ukf_refuses_the_block_naming_it():
    from deepnav.estimation.ukf import run_ukf
    cfg = FilterConfig(layout=LGG, frame="e")
    init = NavInit(np.eye(3), np.zeros(3), np.array([6.4e6, 0, 0]))
    with pytest.raises(ValueError, match="gyro_g_sens"):
        run_ukf(None, np.zeros((10, 3)), np.zeros((10, 3)), 0.01, init, cfg, None, None)


# ----------------------------------------------------------------------------- simulation
SCENARIO = """
[scenario]
name = "gg-block"
seed = 1
duration = "370 s"

[trajectory]
kind = "segments"
rate = "100 Hz"

[trajectory.segments]
lat0 = "34.0 deg"
lon0 = "108.9 deg"
h0 = "1500 m"
heading0 = "45 deg"
speed0 = "80 m/s"
bank = "none"              # turns give lateral specific force: every column of G_g is excited

[[trajectory.segments.legs]]
type = "straight"
duration = "20 s"
[[trajectory.segments.legs]]
type = "accelerate"
duration = "20 s"
d_speed = "40 m/s"
[[trajectory.segments.legs]]
type = "turn"
d_heading = "120 deg"
rate = "6 deg/s"
[[trajectory.segments.legs]]
type = "climb"
d_height = "500 m"
fpa = "10 deg"
[[trajectory.segments.legs]]
type = "turn"
d_heading = "-200 deg"
rate = "8 deg/s"
[[trajectory.segments.legs]]
type = "accelerate"
duration = "20 s"
d_speed = "-40 m/s"
[[trajectory.segments.legs]]
type = "turn"
d_heading = "180 deg"
rate = "6 deg/s"
[[trajectory.segments.legs]]
type = "straight"
duration = "200 s"

[imu]
grade = "tactical"         # random biases; no scale factor / misalignment (not estimated here)
accel_sf = 0.0
accel_misalign = 0.0
accel_k2 = 0.0
gyro_sf = 0.0
gyro_misalign = 0.0
gyro_g_sens = [[90, -110, -60], [-50, 190, -160], [30, 110, -130]]   # Groves' Demo 7, deg/h/g

[gnss]
start = "2010-07-01T06:00:00"
rate = "10 Hz"
source = "embedded"
clock = "tcxo"
iono = false
tropo = false
el_mask = "10 deg"

[filter]
coupling = "tight"
blocks = ["pos", "vel", "att", "accel_bias", "gyro_drift", "gyro_g_sens", "clock"]
frame = "e"
att_sigma = ["0.1 deg", "0.1 deg", "1 deg"]
pos_sigma = "5 m"
vel_sigma = "0.2 m/s"
gyro_g_sens_sigma = "5.9e-5 rad/s/(m/s^2)"     # = 122 deg/h/g (his entries: rms 114 deg/h/g)
"""
SEEDS = (1, 2, 3, 4)


@pytest.fixture(scope="module")
def mc(tmp_path_factory):
    from deepnav.analysis.consistency import error_state, nees
    from deepnav.pipeline import compute_errors, estimate, simulate
    from deepnav.scenarios.config import load_scenario
    p = tmp_path_factory.mktemp("gg") / "gg.toml"
    p.write_text(SCENARIO)
    sc = load_scenario(p)
    L = sc.filter.layout
    cfg17 = dataclasses.replace(sc.filter, layout=StateLayout.preset("bias17"))
    out = []
    for seed in SEEDS:
        sim = simulate(sc, seed)
        assert np.array_equal(sim.imu.errors.G, G_GROVES)
        res, _ = estimate(sim, seed)
        if seed == SEEDS[0]:
            out_rec = _recording(sim, seed, res)
        res17, _ = estimate(sim, seed, cfg=cfg17)
        e, e17 = compute_errors(sim, res), compute_errors(sim, res17)
        # error state at the last stored covariance, G block: true - estimated
        j = res.P_idx[-1]
        x = error_state(e, res, [j])
        jo = int(np.searchsorted(res.out_idx, j))
        x[0, L.gyro_g_sens] = (G_GROVES - res.gsens[jo]).ravel()
        P = res.P_hist[-1:]
        late = res.t >= 100.0
        out.append(dict(
            z=(G_GROVES - res.gsens[jo]) / np.sqrt(np.diag(P[0])[L.gyro_g_sens]).reshape(3, 3),
            sig=np.sqrt(np.diag(P[0])[L.gyro_g_sens]),
            nees_all=float(nees(x, P)[0]), nees_G=float(nees(x, P, np.arange(L.gyro_g_sens.start,
                                                                              L.gyro_g_sens.stop))[0]),
            nees_nav=float(nees(x, P, np.arange(9))[0]),
            att=np.sqrt(np.mean(e["att"][late] ** 2, 0)), att17=np.sqrt(np.mean(e17["att"][late] ** 2, 0)),
            d=np.abs(e["params"][-1, 15:18]), d17=np.abs(e17["params"][-1, 15:18]), n=L.n))
    out[0]["rec"] = out_rec
    return out


def _recording(sim, seed, res):
    """The smoother's recording pass (the engine loop with record=True) and the RTS
    smoother over it, with the block in the layout."""
    from deepnav.estimation.smoother import rts_smooth, run_recording_filter
    from deepnav.pipeline import initial_state, receiver_epochs, seed_streams
    sc = sim.scenario
    epochs = receiver_epochs(sim)
    init = initial_state(sim, seed_streams(seed)["init"], epochs)
    spec = sc.tuning.spec if sc.tuning.spec is not None else sc.imu
    rec = run_recording_filter(sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, sc.filter,
                               spec, epochs)
    sm = rts_smooth(rec)
    L = sc.filter.layout
    sl = L.gyro_g_sens
    k = int(np.searchsorted(rec.t_meas, 100.0))
    return dict(P_rec=rec.P_final[sl, sl], P_fwd=res.P_final[sl, sl], sig_fwd_100=np.sqrt(np.diag(rec.Pp[k])[sl]),
                sig_sm_100=sm.sigma[k, sl], d_last=sm.d[-1, sl], finite=bool(np.isfinite(sm.P).all()))


@pytest.mark.slow
def test_block_estimates_G_within_3_sigma(mc):
    """Every entry of G_g within 3 sigma of the truth, as far as chance allows: of the
    9 x 4 normalized errors a consistent filter puts 0.1 beyond 3 sigma on average, so at
    most one may be (P(>= 2) = 0.5 %), none beyond 4; the seed mean of each entry's
    normalized error within 3 / sqrt(N). Measured (seeds 1-4): max |z| 3.17 (G_zz, seed
    4; the next largest 1.87)."""
    prior = 5.9e-5
    z = np.array([r["z"] for r in mc])
    print("normalized G_g errors per seed (rows xx xy xz yx ... zz):\n", np.round(z.reshape(len(mc), 9), 2))
    assert np.sum(np.abs(z) > 3.0) <= 1 and np.all(np.abs(z) < 4.0), z
    assert np.all(np.abs(z.mean(0)) < 3.0 / np.sqrt(len(mc))), z.mean(0)
    for r in mc:
        # not vacuous: the manoeuvres make every entry observable (posterior << prior)
        assert np.all(r["sig"] < 0.25 * prior), r["sig"] / DPHG


@pytest.mark.slow
def test_nees_in_band_over_the_seeds(mc):
    from deepnav.analysis.consistency import chi2_bounds
    """Seed-average NEES at the last stored covariance (t = 370 s) of the G_g block and of
    the navigation states in their two-sided 95 % chi-square bands. The full 26-state
    NEES is printed, not asserted: it is high (measured 32.0 for 26 dof over seeds 1-4)
    with or without the block, from the clock (flicker h_-1 of the TCXO not in the filter
    model) and Gauss-Markov accelerometer biases (8 seeds: the same scenario without G_g
    and bias17 gives 25.4 for 17 dof, the G_g filter 34.5 for 26: equal excess)."""
    N = len(mc)
    print("NEES (26 states):", [round(r["nees_all"], 1) for r in mc])
    for key, dof in (("nees_G", 9), ("nees_nav", 9)):
        avg = np.mean([r[key] for r in mc])
        lo, hi = chi2_bounds(dof, N)
        print(key, round(avg, 2), "band", round(lo, 2), round(hi, 2))
        assert lo < avg < hi, (key, avg, lo, hi)


@pytest.mark.slow
def test_filter_without_the_block_is_worse(mc):
    att = np.mean([r["att"] for r in mc], 0)
    att17 = np.mean([r["att17"] for r in mc], 0)
    d = np.mean([r["d"] for r in mc], 0)
    d17 = np.mean([r["d17"] for r in mc], 0)
    print("attitude rms after 100 s, arcmin (x y z): with G block", att * 180 / np.pi * 60,
          "bias17", att17 * 180 / np.pi * 60)
    print("final |gyro bias error| deg/h: with", d / (np.pi / 180 / 3600), "bias17", d17 / (np.pi / 180 / 3600))
    assert np.all(att17 > 10 * att)
    assert np.linalg.norm(d17) > 5 * np.linalg.norm(d)


@pytest.mark.slow
def test_recording_pass_and_smoother_carry_the_block(mc):
    """The recording pass (same kernel, record=True) gives the forward pass's G_g
    covariance; the RTS smoother runs over the 26 states and, at t = 100 s, knows the
    G_g entries better than the forward filter did then (later manoeuvres)."""
    r = mc[0]["rec"]
    assert r["finite"]
    assert np.allclose(r["P_rec"], r["P_fwd"], rtol=1e-6, atol=0)
    assert np.all(r["d_last"] == 0.0)                  # last epoch: smoothed = forward
    assert np.all(r["sig_sm_100"] <= r["sig_fwd_100"] * (1 + 1e-9))
    assert np.any(r["sig_sm_100"] < 0.5 * r["sig_fwd_100"])


@pytest.mark.slow
def test_groves_demo7_with_the_block_stays_his():
    """Demo 7 (examples/groves_demo7.toml, his 17-state filter) with the block added: in
    his 60 s on Profile_1 G_g is not observable (posterior sigma = prior to 3 digits;
    its z column is confounded with his 200 deg/h gyro-bias prior, the others see ~0.1 g
    horizontal specific force), so his velocity / attitude rms stay within 20 % (20
    seeds: changes <= 2 %, docs/engine.md)."""
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    if not (root / ".." / "shared" / "data" / "groves-profile-1" / "Profile_1.csv").exists():
        pytest.skip("shared data groves-profile-1/Profile_1.csv absent")
    import sys
    sys.path.insert(0, str(root / "tests" / "scenarios"))
    from test_groves_demo7 import EXAMPLE, GROVES_ATT, GROVES_VEL, ned_rms

    from deepnav.scenarios.config import load_scenario
    sc = load_scenario(EXAMPLE)
    Lg = StateLayout(("pos", "vel", "att", "accel_bias", "gyro_drift", "gyro_g_sens", "clock"))
    sg = dataclasses.replace(sc, filter=dataclasses.replace(sc.filter, layout=Lg))
    R = np.array([ned_rms(sg, s) for s in range(1, 6)])
    vel, att = R[:, 1].mean(0), R[:, 2].mean(0)
    print("Demo 7 + gyro_g_sens: vel", vel, "att", att)
    assert np.all(np.abs(vel / GROVES_VEL - 1) < 0.2) and np.all(np.abs(att / GROVES_ATT - 1) < 0.2)
