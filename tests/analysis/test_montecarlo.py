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
