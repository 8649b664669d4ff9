import numpy as np
import pytest

from deepnav.analysis.claims import CLAIMS, claim_metrics
from deepnav.analysis.consistency import chi2_bounds, nees
from deepnav.analysis.montecarlo import replay_run, run_montecarlo, run_seed
from deepnav.scenarios.config import load_scenario


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    p = tmp_path_factory.mktemp("mc") / "short.toml"
    p.write_text('extends = "paper"\n[scenario]\nname = "short"\nduration = "40 s"\n'
                 '[trajectory.ballistic]\nduration = "40 s"\n[gnss]\nrate = "10 Hz"\n')
    return load_scenario(p)


def test_runs_are_seeded_and_replayable(short):
    mc = run_montecarlo(short, 3, workers=1)
    assert [r.index for r in mc.runs] == [0, 1, 2]
    assert len({r.entropy for r in mc.runs}) == 1 and len({r.spawn_key for r in mc.runs}) == 3
    # run 1 replayed alone gives the same error history
    rr = replay_run(short, 3, 1)
    from deepnav.analysis.consistency import error_state
    e = error_state(rr.errors, rr.result, rr.result.P_idx)
    assert np.array_equal(e, mc.runs[1].err)
    # and different runs differ
    assert not np.allclose(mc.runs[0].err, mc.runs[2].err)
    assert run_seed(short.seed, 3, 1).spawn_key == mc.runs[1].spawn_key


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
    for ra, rb in zip(mc.runs, local.runs):
        assert np.array_equal(ra.err, rb.err)


def test_nees_of_gaussian_samples_matches_chi2():
    rng = np.random.default_rng(3)
    n, J = 6, 20000
    A = rng.standard_normal((n, n))
    P = A @ A.T + np.diag(np.logspace(-8, 2, n))      # badly scaled on purpose
    e = rng.multivariate_normal(np.zeros(n), P, size=J)
    v = nees(e, np.broadcast_to(P, (J, n, n)))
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
