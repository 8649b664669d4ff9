"""The sigma-point filter: its algebra against references, its error-state map against
the definitions, its propagation and update against the EKF where both must agree
(short segments of the paper's flight, small errors), and Monte Carlo consistency."""
import dataclasses

import numpy as np
import pytest
from scipy.stats import chi2

from deepnav.attitude import dcm_to_rotvec, rotvec_to_dcm
from deepnav.estimation import _ukf_kernels as UK
from deepnav.estimation.engine import NavInit, run_filter
from deepnav.estimation.layout import StateLayout
from deepnav.estimation.ukf import UkfConfig, perturb_state, run_ukf, state_error, ut_weights


# ----------------------------------------------------------------------------- algebra
@pytest.mark.parametrize("ukf", [UkfConfig(), UkfConfig(1.0, 0.0, 0.0), UkfConfig(0.5, 2.0, 1.0)])
def test_ut_weights_reproduce_linear_moments(rng, ukf):
    n = 12
    gam, Wm0, Wc0, Wi = ut_weights(n, ukf)
    assert Wm0 + 2 * n * Wi == pytest.approx(1.0, abs=1e-14)
    A = rng.standard_normal((n, n))
    P = A @ A.T + np.eye(n)
    S = np.linalg.cholesky(P)
    m = rng.standard_normal(n)
    X = np.vstack([m, m + gam * S.T, m - gam * S.T])          # (2n+1, n)
    W_m = np.r_[Wm0, np.full(2 * n, Wi)]
    W_c = np.r_[Wc0, np.full(2 * n, Wi)]
    B = rng.standard_normal((5, n))
    Y = X @ B.T + 3.0
    ybar = W_m @ Y
    Py = (W_c[:, None] * (Y - ybar)).T @ (Y - ybar)
    assert np.allclose(ybar, B @ m + 3.0, atol=1e-10)
    assert np.allclose(Py, B @ P @ B.T, rtol=1e-10, atol=1e-9)


def test_ut_weights_reject_bad_parameters():
    with pytest.raises(ValueError, match="n \\+ lambda"):
        ut_weights(10, UkfConfig(alpha=1.0, kappa=-10.0))
    with pytest.raises(ValueError, match="alpha"):
        UkfConfig(alpha=0.0)


def _nominal(rng):
    C = rotvec_to_dcm(rng.standard_normal(3))
    return NavInit(C, rng.standard_normal(3) * 300, rng.standard_normal(3) * 1e5, 1234.5, 0.7,
                   rng.standard_normal(27) * 1e-4)


def test_error_map_follows_the_definitions_and_round_trips(rng):
    L = StateLayout.preset("paper38")
    nom = _nominal(rng)
    dx = rng.standard_normal(L.n) * 1e-3
    dx[L.att] = [0.02, -0.05, 0.01]
    st = perturb_state(L, nom, dx)
    # definitions: dr = r_hat - r, dv = v_hat - v, C_hat = exp(-[phi x]) C, residuals true - est
    assert np.allclose(nom.r - st.r, dx[L.pos], atol=1e-9)
    assert np.allclose(nom.v - st.v, dx[L.vel], atol=1e-12)
    assert np.allclose(nom.C_nb, rotvec_to_dcm(-dx[L.att]) @ st.C_nb, atol=1e-13)
    # the analysis convention (pipeline.compute_errors): att = -rotvec(C_hat C^T)
    assert np.allclose(-dcm_to_rotvec(nom.C_nb @ st.C_nb.T), dx[L.att], atol=1e-12)
    for k, s in enumerate(L.param_index):
        assert st.p[k] - nom.p[k] == pytest.approx(dx[s], abs=1e-15)
    assert (st.cdt - nom.cdt, st.cddt - nom.cddt) == pytest.approx(tuple(dx[L.clock]), abs=1e-9)
    assert np.allclose(state_error(L, nom, st), dx, rtol=1e-9, atol=1e-12)
    # reduced layout: states not estimated are left untouched
    L17 = StateLayout.preset("bias17")
    st17 = perturb_state(L17, nom, dx[:L17.n])
    assert np.array_equal(st17.p[3:15], nom.p[3:15])
    assert np.allclose(state_error(L17, nom, st17), dx[:L17.n], rtol=1e-9, atol=1e-12)


def test_sqrt_cov_scaled_cholesky_and_jitter(rng):
    n = 38
    A = rng.standard_normal((n, n))
    R = A @ A.T / n + 0.1 * np.eye(n)
    d = np.sqrt(np.diag(R))
    R = R / np.outer(d, d)
    sig = 10.0 ** rng.uniform(-7, 1.5, n)           # 17 decades of variance
    P = R * np.outer(sig, sig)
    S, Rw, Lw, dsc = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)
    assert UK.sqrt_cov(P, S, Rw, Lw, dsc) == 0.0
    assert np.allclose((S @ S.T) / np.outer(sig, sig), R, rtol=0, atol=1e-12)
    assert np.allclose(np.triu(S, 1), 0.0)
    # rank-deficient (two identical states): needs a jitter, and stays close
    Pd = P.copy()
    Pd[1, :] = Pd[0, :] * sig[1] / sig[0]
    Pd[:, 1] = Pd[:, 0] * sig[1] / sig[0]
    Pd[1, 1] = sig[1] ** 2
    jit = UK.sqrt_cov(Pd, S, Rw, Lw, dsc)
    assert 0.0 < jit <= 1e-8
    assert np.allclose((S @ S.T) / np.outer(sig, sig), Pd / np.outer(sig, sig), atol=10 * jit)


def test_ut_update_equals_kalman_for_linear_measurement(rng):
    """With Z_i = H X_i + c the unscented update is the Kalman update exactly (x, P, NIS),
    and the chi-square gate rejects an outlier on its own prior residual."""
    n, m = 38, 14
    A = rng.standard_normal((n, n))
    P = A @ A.T / n + np.diag(rng.uniform(0.1, 2, n))
    gam, Wm0, Wc0, Wi = ut_weights(n)
    S = np.linalg.cholesky(P)
    X = np.vstack([np.zeros(n), gam * S.T, -gam * S.T])
    H = rng.standard_normal((m, n)) * (rng.uniform(size=(m, n)) < 0.3)
    c = rng.standard_normal(m) * 100
    Z = X @ H.T + c
    Rd = rng.uniform(0.5, 2.0, m)
    z = c + H @ (np.linalg.cholesky(P) @ rng.standard_normal(n)) + rng.standard_normal(m) * np.sqrt(Rd)
    z[5] += 1e3                                        # outlier
    P1, dx = P.copy(), np.zeros(n)
    res, s, ok = np.empty(m), np.empty(m), np.zeros(m, np.bool_)
    work = (np.empty((n, m)), np.empty((m, m)), np.zeros((m, m)), np.empty(m))
    nis, cnt = UK.ut_update(P1, S, gam, Wm0, Wc0, Wi, Z, z, Rd, m, 25.0, dx, res, s, ok, *work)
    keep = np.arange(m) != 5
    assert cnt == m - 1 and list(ok) == list(keep)
    Hk = H[keep]
    Sk = Hk @ P @ Hk.T + np.diag(Rd[keep])
    Kk = P @ Hk.T @ np.linalg.inv(Sk)
    nu = (z - c)[keep]
    I = np.eye(n)
    Pj = (I - Kk @ Hk) @ P @ (I - Kk @ Hk).T + Kk @ np.diag(Rd[keep]) @ Kk.T
    assert np.allclose(dx, Kk @ nu, atol=1e-10)
    assert np.allclose(P1, Pj, atol=1e-10)
    assert np.allclose(P1, P1.T, atol=0)
    assert nis == pytest.approx(nu @ np.linalg.solve(Sk, nu), rel=1e-9)
    assert np.allclose(s, np.diag(H @ P @ H.T) + Rd, rtol=1e-10)


# ----------------------------------------------------------------------------- against the EKF
def _short(duration, frame="l", layout="paper38"):
    from deepnav.scenarios.config import load_scenario
    sc = load_scenario("paper")
    f = dataclasses.replace(sc.filter, frame=frame, layout=StateLayout.preset(layout))
    return dataclasses.replace(sc, duration=duration, filter=f,
                               ballistic=dataclasses.replace(sc.ballistic, duration=duration))


def _setup(sc, seed):
    from deepnav import pipeline as P
    sim = P.simulate(sc, seed)
    ep = P.receiver_epochs(sim)
    init = P.initial_state(sim, P.seed_streams(seed)["init"], ep)
    return sim, ep, (sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, sc.filter, sc.imu)


@pytest.fixture(scope="module")
def paper40():
    sc = _short(40.0)
    return sc, _setup(sc, 7)


def test_propagation_without_measurements_matches_ekf_covariance(paper40):
    """Sigma points through the nonlinear mechanization against P <- Phi P Phi^T + Q with
    the EKF's F, over the first 20 s of the boost (4 g, pitch-over, wobble): the two
    propagations are independent derivations of the same error dynamics."""
    sc, (sim, ep, args) = paper40
    n20 = int(round(20.0 / sim.truth.dt))
    a = (args[0], args[1][:n20], args[2][:n20]) + args[3:]
    re = run_filter(*a, None)
    ru = run_ukf(*a, None)
    L = sc.filter.layout
    ratio = ru.sigma[1:] / re.sigma[1:]
    # velocity sigma doubles in 20 s (bias, scale factor, attitude x 4 g)
    assert re.sigma[-1, L.vel].max() > 1.8 * sc.filter.vel_sigma
    assert np.abs(ratio - 1).max() < 1e-3, np.abs(ratio - 1).max(axis=0)
    # correlations too (full final P), and they are not trivial
    d_e, d_u = np.sqrt(np.diag(re.P_final)), np.sqrt(np.diag(ru.P_final))
    Re, Ru = re.P_final / np.outer(d_e, d_e), ru.P_final / np.outer(d_u, d_u)
    assert np.abs(Re - Ru).max() < 2e-3
    assert np.abs(Re[L.vel, 9:36]).max() > 0.2
    # the nominal stays the INS solution (mean shift from the 2nd-order terms is tiny)
    assert np.abs(ru.r - re.r).max() < 0.02 * re.sigma[-1, L.pos].min()


@pytest.mark.parametrize("frame", ["l", "e"])
def test_ukf_agrees_with_ekf_on_short_segment(frame, paper40):
    """Small errors, short segment: the two filters must give the same estimates (within
    a small fraction of sigma) and the same sigmas (within 5 %), every state, all run."""
    if frame == "l":
        sc, (sim, ep, args) = paper40
    else:
        sc = _short(15.0, frame="e")
        sim, ep, args = _setup(sc, 3)
    re = run_filter(*args, ep)
    ru, st = run_ukf(*args, ep, return_stats=True)
    L = sc.filter.layout
    assert st.n_jitter == 0
    assert re.nmeas.sum() > 0 and np.array_equal(re.accepted, ru.accepted)
    j = re.t >= 1.0
    sig_ratio = ru.sigma[j] / re.sigma[j]
    assert np.abs(sig_ratio - 1).max() < 0.02, np.abs(sig_ratio - 1).max(axis=0)
    from deepnav import pipeline as P
    from deepnav.analysis.consistency import error_state
    ee = error_state(P.compute_errors(sim, re), re, re.out_idx)
    eu = error_state(P.compute_errors(sim, ru), ru, ru.out_idx)
    dz = np.abs(eu - ee)[j] / re.sigma[j]
    assert dz.max() < 0.05, (dz.max(), L.labels[int(np.argmax(dz.max(axis=0)))])
    # and they are actually estimating (errors are not tiny compared with the difference)
    assert np.abs(ee[j] / re.sigma[j]).mean() > 20 * dz.mean()
    assert np.nanmean(ru.nis / np.maximum(ru.nmeas, 1)) == pytest.approx(
        np.nanmean(re.nis / np.maximum(re.nmeas, 1)), rel=0.02)


def test_rejects_unsupported_configurations(paper40):
    sc, (sim, ep, args) = paper40
    a = args[:5] + (dataclasses.replace(sc.filter, closed_loop=False),) + args[6:]
    with pytest.raises(ValueError, match="closed-loop"):
        run_ukf(*a, ep)
    from deepnav.estimation.engine import LooseEpochs
    le = LooseEpochs(np.array([1]), np.zeros((1, 6)), np.ones((1, 6)))
    with pytest.raises(ValueError, match="tight coupling only"):
        run_ukf(*args, le)


# ----------------------------------------------------------------------------- consistency
def test_monte_carlo_errors_consistent_with_ukf_sigma():
    """Seeded runs of the first 25 s of the paper's flight (38 states; the truth IMU has
    exactly the modelled errors): the average NEES over runs of the navigation states
    (9 dof) and of all states (38 dof) at 5, 10, ... 25 s is inside its 99.9 % chi-square
    bounds; a filter reporting sigmas 40 % too small would be outside them (checked on
    the same errors). (A 17-state filter on this truth fails it: the unmodelled scale
    factors and misalignments make it overconfident, NEES ~ 5x.)"""
    from deepnav import pipeline as P
    from deepnav.analysis.consistency import error_state
    sc = _short(25.0)
    seeds = np.random.SeedSequence(99).spawn(6)
    nav = np.r_[0:9]
    stats = {"nav": [], "all": [], "nav_small": []}
    for s in seeds:
        sim, ep, args = _setup(sc, s)
        res = run_ukf(*args, ep, p_rate_hz=0.2)
        err = P.compute_errors(sim, res)
        at = res.P_idx[1:]
        e = error_state(err, res, at)
        Pj = res.P_hist[1:]
        for key, idx, f in (("nav", nav, 1.0), ("all", np.arange(res.layout.n), 1.0), ("nav_small", nav, 0.6)):
            Pi = Pj[:, idx][:, :, idx] * f ** 2
            stats[key].append([ei[idx] @ np.linalg.solve(Pk, ei[idx]) for ei, Pk in zip(e, Pi)])
    N = len(seeds)
    for key, dof in (("nav", 9), ("all", 38)):
        avg = np.mean(stats[key], axis=0)
        lo, hi = chi2.ppf([0.0005, 0.9995], N * dof) / N
        assert np.all((avg > lo) & (avg < hi)), (key, avg, lo, hi)
    # the test has power: 0.6 x sigma (NEES x 2.8) is rejected at some time
    lo, hi = chi2.ppf([0.0005, 0.9995], N * 9) / N
    assert np.any(np.mean(stats["nav_small"], axis=0) > hi)


@pytest.mark.parametrize("kw, match", [
    ({"dt": "ones"}, "'dt'"), ({"lever_b": (0.0, 0.0, 1.0)}, "'lever_b'"), ({"constraints": "cons"}, "'constraints'"),
    ({"layout": "isb"}, "isb_C"), ({"init_isb": True}, "init.isb")])
def test_refuses_what_the_ekf_has_and_the_ukf_has_not_by_name(paper40, kw, match):
    """The UKF loop has no per-sample intervals, lever arm, constraints or inter-system
    biases: each is refused by name instead of being ignored."""
    from deepnav.estimation.constraints import ConstraintEpochs
    sc, (sim, ep, args) = paper40
    a = list(args)
    extra = {}
    if "dt" in kw:
        extra["dt"] = np.full(a[1].shape[0], a[3])
    if "lever_b" in kw:
        extra["lever_b"] = kw["lever_b"]
    if "constraints" in kw:
        extra["constraints"] = ConstraintEpochs(np.array([5]), np.array([1]))
    if "layout" in kw:
        a[5] = dataclasses.replace(a[5], layout=StateLayout(a[5].layout.blocks + ("isb_C",)))
    if "init_isb" in kw:
        a[4] = dataclasses.replace(a[4], isb=np.array([0.0, 0.0, 5.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match=match):
        run_ukf(*a, ep, **extra)
    # a zero lever arm is no lever arm
    if "lever_b" in kw:
        n = int(round(0.5 / a[3]))
        short = (a[0], a[1][:n], a[2][:n]) + tuple(a[3:])
        assert run_ukf(*short, None, lever_b=(0.0, 0.0, 0.0)).r.shape[0] > 1
