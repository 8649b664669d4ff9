import numpy as np
import pytest

from deepnav import pipeline as P
from deepnav.analysis.claims import CLAIMS, claim_metrics
from deepnav.analysis.consistency import chi2_bounds, error_state, nees
from deepnav.analysis.montecarlo import replay_run, run_montecarlo, run_seed
from deepnav.scenarios.config import load_scenario


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    p = tmp_path_factory.mktemp("mc") / "short.toml"
    p.write_text('extends = "paper"\n[scenario]\nname = "short"\nduration = "40 s"\n'
                 '[trajectory.ballistic]\nduration = "40 s"\n[gnss]\nrate = "10 Hz"\n')
    return load_scenario(p)


def test_seed_streams_do_not_modify_the_seed():
    """SeedSequence.spawn advances the object: seed_streams copies it first, so the same
    object gives the same streams twice, and SeedSequence(s) the streams of the int s."""
    ss = np.random.SeedSequence(11)
    a, b, c = P.seed_streams(ss), P.seed_streams(ss), P.seed_streams(11)
    assert ss.n_children_spawned == 0
    for k in ("imu_errors", "imu_noise", "gnss", "init", "sat_bias"):
        x = a[k].standard_normal(5)
        assert np.array_equal(x, b[k].standard_normal(5)) and np.array_equal(x, c[k].standard_normal(5))
    # the streams are the children (0..3) and (1000,) of the seed, independent of each other
    ref = np.random.default_rng(np.random.SeedSequence(11, spawn_key=(3,))).standard_normal(5)
    assert np.array_equal(P.seed_streams(11)["init"].standard_normal(5), ref)


def test_runs_are_seeded_and_replayable(short):
    mc = run_montecarlo(short, 3, workers=1)
    assert [r.index for r in mc.runs] == [0, 1, 2]
    assert [r.seed for r in mc.runs] == [short.seed, short.seed + 1, short.seed + 2]
    assert run_seed(short.seed, 1) == short.seed + 1
    # run 1 replayed alone gives the same error history
    rr = replay_run(short, 1)
    e = error_state(rr.errors, rr.result, rr.result.P_idx)
    assert np.array_equal(e, mc.runs[1].err)
    # and different runs differ
    assert not np.allclose(mc.runs[0].err, mc.runs[2].err)


def test_mc_run_is_the_run_of_its_seed(short):
    """Run k of a campaign of base seed S is `pipeline.run(sc, S + k)` (what `deepnav run
    --seed S+k` calls), bit for bit, also from a worker process."""
    sc = short.with_seed(40)
    mc = run_montecarlo(sc, 3, workers=2)
    assert mc.runs[2].seed == 42
    rr = P.run(short, 42)                   # the scenario's own seed is irrelevant
    assert np.array_equal(error_state(rr.errors, rr.result, rr.result.P_idx), mc.runs[2].err)
    assert np.array_equal(np.sqrt(np.einsum("jii->ji", rr.result.P_hist)), mc.runs[2].sig)
    # a SeedSequence of the same int gives the same run (seed_streams does not spawn from it)
    rs = P.run(short, np.random.SeedSequence(42))
    assert np.array_equal(rs.errors["pos"], rr.errors["pos"])


def test_parallel_equals_serial(short):
    a = run_montecarlo(short, 2, workers=1)
    b = run_montecarlo(short, 2, workers=2)
    for ra, rb in zip(a.runs, b.runs):
        assert np.array_equal(ra.err, rb.err)


def test_dask_local_cluster(short):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        mc = run_montecarlo(short, 2, scheduler=cluster.scheduler_address)
    local = run_montecarlo(short, 2, workers=1)
    assert [r.index for r in mc.runs] == [0, 1]
    assert [r.seed for r in mc.runs] == [short.seed, short.seed + 1]
    for ra, rb in zip(mc.runs, local.runs):
        assert np.array_equal(ra.err, rb.err)


def test_nees_of_gaussian_samples_matches_chi2():
    rng = np.random.default_rng(3)
    n, J = 6, 20000
    A = rng.standard_normal((n, n))
    P_ = A @ A.T + np.diag(np.logspace(-8, 2, n))      # badly scaled on purpose
    e = rng.multivariate_normal(np.zeros(n), P_, size=J)
    v = nees(e, np.broadcast_to(P_, (J, n, n)))
    assert v.mean() == pytest.approx(n, rel=0.03)
    lo, hi = chi2_bounds(n, 50)
    assert lo < n < hi and hi - lo < 2 * n


def test_claim_metric_is_windowed_max_and_bounds_are_si():
    from types import SimpleNamespace

    from deepnav.constants import ARCMIN
    from deepnav.estimation.layout import StateLayout
    L = StateLayout.preset("paper38")
    t = np.linspace(0, 800, 801)
    err = {"t": t, "pos": np.zeros((801, 3)), "vel": np.zeros((801, 3)), "att": np.zeros((801, 3)),
           "params": np.zeros((801, 27))}
    err["att"][50, 1] = 10 * ARCMIN            # before the window: ignored
    err["att"][400, 1] = 1.5 * ARCMIN          # inside
    err["params"][200, 0] = 5e-4               # b_x outside its 300-600 s window
    err["params"][500, 0] = -3e-5
    res = SimpleNamespace(layout=L, sigma=np.full((801, L.n), 1e-9))
    m = claim_metrics(err, res)
    assert m["att_yaw"][0] == pytest.approx(1.5 * ARCMIN)
    assert m["accel_bias_x"][0] == pytest.approx(3e-5)
    c = {c.key: c for c in CLAIMS}
    assert c["att_yaw"].bound_si == pytest.approx(2 * ARCMIN)
    assert m["att_yaw"][0] < c["att_yaw"].bound_si
    assert c["accel_k2_x"].bound_si == 1e-7


def test_prior_adjusted_mean_known_answers():
    """y = x0: the adjusted mean is the known mean of x0, exactly, with beta 1 and no
    spread; y independent of x0: beta ~ 0 and the plain mean."""
    from deepnav.analysis.consistency import prior_adjusted_mean
    rng = np.random.default_rng(5)
    x0 = rng.chisquare(27, 100) + 1.5                 # a campaign whose draws came out high
    est, se, beta = prior_adjusted_mean(x0, x0, 27)
    assert est == pytest.approx(27.0, abs=1e-12) and se == pytest.approx(0.0, abs=1e-12)
    assert beta == pytest.approx(1.0)
    y = rng.chisquare(27, 100)
    est, se, beta = prior_adjusted_mean(x0, y, 27)
    assert abs(beta) < 0.3 and est == pytest.approx(y.mean() - beta * (x0.mean() - 27))
    with pytest.raises(ValueError, match="two"):
        prior_adjusted_mean(x0, y[:5], 27)


def test_prior_adjusted_nees_of_an_exact_kalman_filter():
    """An exact Kalman filter of 6 random constants drawn from P0, 2 of them measured
    directly (10 measurements of 1-sigma 0.5), the other 4 never: the time-mean NEES of a
    campaign carries the draw's fluctuation (the unmeasured states keep their initial
    normalized error), the prior-adjusted mean does not. Over 400 campaigns of 50 runs
    both average 6 (consistent filter), the adjusted one with a smaller spread (0.6x), which
    its standard error predicts."""
    from deepnav.analysis.consistency import prior_adjusted_mean
    rng = np.random.default_rng(11)
    C, N, K, n, s = 400, 50, 10, 6, 0.5
    x = rng.standard_normal((C, N, n))                # P0 = I
    z = x[:, :, None, :2] + s * rng.standard_normal((C, N, K, 2))
    nees_t = np.empty((C, N, K + 1))
    nees_t[..., 0] = (x ** 2).sum(-1)
    for k in range(1, K + 1):
        Pk = 1.0 / (1.0 + k / s ** 2)
        xh = Pk * z[:, :, :k].sum(2) / s ** 2
        nees_t[..., k] = ((x[..., :2] - xh) ** 2).sum(-1) / Pk + (x[..., 2:] ** 2).sum(-1)
    y = nees_t.mean(-1)
    raw = y.mean(1)
    res = np.array([prior_adjusted_mean(nees_t[c, :, 0], y[c], n) for c in range(C)])
    adj, se = res[:, 0], res[:, 1]
    assert raw.mean() == pytest.approx(n, abs=0.05) and adj.mean() == pytest.approx(n, abs=0.05)
    assert adj.std() < 0.7 * raw.std()              # 0.60 here
    assert se.mean() == pytest.approx(adj.std(), rel=0.15)


def test_block_nees_closed_form():
    """Two runs: per-block t = 0 values, time-means, the change over the flight and the
    band of each block's own dof."""
    from types import SimpleNamespace

    from deepnav.analysis.montecarlo import MonteCarloResult, prior_is_filter_prior
    from deepnav.imu.model import PARAM_NAMES
    labels = ("dr_x", "dr_y", "dr_z", "dv_x", "dv_y", "dv_z", "phi_x", "phi_y", "phi_z") + tuple(PARAM_NAMES)
    t = np.arange(5.0)
    runs = []
    for k, (a, g) in enumerate(((15.0, 12.0), (17.0, 14.0))):
        na = np.r_[a, np.full(4, a + 1.0)]          # time-mean a + 0.8, change +0.8
        ng = np.full(5, g)
        runs.append(SimpleNamespace(index=k, seed=k, t=t, labels=labels, filled=(True,) * len(labels),
                                    nees_nav=np.full(5, 9.0), nees_accel=na, nees_gyro=ng, nees_instr=na + ng))
    mc = MonteCarloResult(runs, "syn", 0, (), prior_matches=True)
    b = {r["block"]: r for r in mc.block_nees()}
    assert [b[k]["dof"] for k in ("navigation", "accelerometer", "gyro", "instruments")] == [9, 15, 12, 27]
    assert b["accelerometer"]["t0"] == 16.0 and b["accelerometer"]["mean"] == pytest.approx(16.8)
    assert b["accelerometer"]["change"] == pytest.approx(0.8) and b["gyro"]["change"] == 0.0
    assert (b["gyro"]["lo"], b["gyro"]["hi"]) == pytest.approx(chi2_bounds(12, 2))
    assert b["instruments"]["mean"] == pytest.approx(29.8) and b["navigation"]["inside"]
    assert b["gyro"]["adjusted_applies"]
    # the presets draw their truth from the filter's P0; a [filter.tuning] spec does not
    assert prior_is_filter_prior(load_scenario("paper")) and prior_is_filter_prior(load_scenario("paper-excited"))


def test_filter_tuning_breaks_the_prior_match(tmp_path):
    from deepnav.analysis.montecarlo import prior_is_filter_prior
    p = tmp_path / "tuned.toml"
    p.write_text('extends = "paper"\n[scenario]\nname = "tuned"\n[filter.tuning]\ngyro_bias_sigma = "0.05 deg/h"\n')
    assert not prior_is_filter_prior(load_scenario(p))
