"""Carlson's federated filter over the engine: exact against the centralized filter when
fused every epoch, conservative and consistent when fused less often."""
import numpy as np
import pytest

from deepnav.attitude import rotvec_to_dcm
from deepnav.estimation.engine import FilterConfig, NavInit, run_filter
from deepnav.estimation.federated import FederatedSession, apply_difference, fuse_information, nav_difference
from deepnav.imu import IMU_GRADES, draw_errors, simulate_imu


def _setup(ballistic, rng, synthetic_gnss, n=3000, step=2):
    tr = ballistic
    spec = IMU_GRADES["paper"]
    err = draw_errors(spec, rng)
    imu = simulate_imu(tr.t[1:n + 1], tr.dtheta_b[:n], tr.dv_b[:n], tr.dt, spec, err, rng)
    idx = np.arange(step, n + 1, step)
    meas = synthetic_gnss(tr.frame, idx, tr.t[idx], tr.r_l[idx], tr.v_l[idx], rng, M=10)
    init = NavInit(rotvec_to_dcm(np.array([2e-4, -3e-4, 1e-4])) @ tr.C_lb[0], tr.v_l[0] + 0.05,
                   tr.r_l[0] + 3.0, cdt=110.0, cddt=0.3)
    return tr, spec, imu, meas, init, err


def test_difference_roundtrip(rng):
    L = FilterConfig().layout
    ref = np.zeros(51)
    ref[0:4] = [0.9, 0.1, -0.3, 0.2]
    ref[0:4] /= np.linalg.norm(ref[0:4])
    ref[4:39] = rng.standard_normal(35)
    dx = rng.standard_normal(L.n) * 1e-3
    dx[[i for i in range(L.n) if i not in L.param_index and i not in range(L.start("pos"), L.start("pos") + 9)
        and ("clock" not in L or i not in (L.start("clock"), L.start("clock") + 1))]] = 0.0
    nav = ref.copy()
    apply_difference(L, nav, dx)
    back = nav_difference(L, ref, nav)
    assert np.abs(back - dx).max() < 1e-13
    nav2 = ref.copy()
    apply_difference(L, nav2, back)
    assert np.abs(nav2 - nav).max() < 1e-13


def test_fuse_information_equals_dense_formula(rng):
    n, G = 12, 3
    scale = 10.0 ** rng.uniform(-6, 2, n)
    Ps, dxs = [], []
    for _ in range(G):
        A = rng.standard_normal((n, n))
        Ps.append(np.outer(scale, scale) * (A @ A.T / n + np.eye(n)))
        dxs.append(scale * rng.standard_normal(n))
    info = sum(np.linalg.inv(P) for P in Ps)
    Pf_ref = np.linalg.inv(info)
    dx_ref = Pf_ref @ sum(np.linalg.inv(P) @ d for P, d in zip(Ps, dxs))
    dxf, Pf = fuse_information(dxs, Ps, scale)
    s = np.outer(scale, scale)
    assert np.abs((Pf - Pf_ref) / s).max() < 1e-10
    assert np.abs((dxf - dx_ref) / scale).max() < 1e-10


def test_fusion_every_epoch_equals_centralized(ballistic, rng, synthetic_gnss):
    """Fusion-reset every epoch: the information form adds exactly (module doc)."""
    tr, spec, imu, meas, init, _ = _setup(ballistic, rng, synthetic_gnss)
    cfg = FilterConfig(clk_sigma=(300.0, 3.0), gate=0.0)
    cen = run_filter(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, cfg, spec, meas)
    groups = [np.arange(0, 4), np.arange(4, 7), np.arange(7, 10)]
    fed = FederatedSession(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, cfg, spec, groups,
                           beta=[0.5, 0.3, 0.2], fusion_every=1)
    fed.advance(fed.N, meas)
    res = fed.result()
    assert fed.n_fusions == meas.idx.size
    assert np.array_equal(res.out_idx, cen.out_idx)
    assert np.abs(res.r - cen.r).max() < 1e-6
    assert np.abs(res.v - cen.v).max() < 1e-8
    assert np.abs(res.params - cen.params).max() / np.abs(cen.params).max() < 1e-6
    rel = np.abs(res.sigma[-1] - cen.sigma[-1]) / cen.sigma[-1]
    assert rel.max() < 1e-6
    # the NIS is the locals' (innovation variance from P / beta_g): not the centralized one
    assert np.array_equal(res.nmeas, cen.nmeas)


def test_slow_fusion_is_conservative_and_consistent(ballistic, rng, synthetic_gnss):
    """Fusion every 25 epochs (0.25 s): the fused covariance bounds the centralized one
    (information lost between fusions) and the actual errors stay inside it."""
    tr, spec, imu, meas, init, err = _setup(ballistic, rng, synthetic_gnss, n=4000)
    cfg = FilterConfig(clk_sigma=(300.0, 3.0))
    cen = run_filter(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, cfg, spec, meas)
    groups = [np.arange(0, 5), np.arange(5, 10)]
    fed = FederatedSession(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, cfg, spec, groups, fusion_every=25)
    fed.advance(fed.N, meas)
    res = fed.result()
    assert fed.n_fusions == meas.idx.size // 25
    L = cfg.layout
    j = np.searchsorted(res.out_idx, meas.idx[25 * fed.n_fusions - 1])     # last fusion sample
    nav = np.r_[L.start("pos"):L.start("pos") + 6]
    assert np.all(res.sigma[j, nav] >= cen.sigma[j, nav] * (1 - 1e-9))
    assert np.all(res.sigma[j, nav] < 3.0 * cen.sigma[j, nav])         # but not useless
    e_r = res.r[j] - tr.r_l[res.out_idx[j]]
    e_v = res.v[j] - tr.v_l[res.out_idx[j]]
    assert np.all(np.abs(e_r) < 4 * res.sigma[j, L.pos])
    assert np.all(np.abs(e_v) < 4 * res.sigma[j, L.vel])


def test_no_reset_mode_runs_and_differs(ballistic, rng, synthetic_gnss):
    tr, spec, imu, meas, init, _ = _setup(ballistic, rng, synthetic_gnss, n=1000)
    cfg = FilterConfig(clk_sigma=(300.0, 3.0))
    groups = [np.arange(0, 5), np.arange(5, 10)]
    a = FederatedSession(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, cfg, spec, groups, fusion_every=10)
    b = FederatedSession(tr.frame, imu.dtheta_b, imu.dv_b, tr.dt, init, cfg, spec, groups, fusion_every=10,
                         reset=False)
    a.advance(a.N, meas)
    b.advance(b.N, meas)
    ra, rb = a.result(), b.result()
    assert np.isfinite(rb.r).all() and np.isfinite(rb.sigma).all()
    assert np.abs(ra.r[-1] - rb.r[-1]).max() > 0.0


@pytest.mark.parametrize("kw, match", [
    (dict(groups=[[0, 1], [1, 2]]), "two groups"),
    (dict(groups=[[0], [1]], beta=[0.7, 0.7]), "beta"),
    (dict(groups=[[0], [1]], fusion_every=0), "fusion_every"),
])
def test_bad_configuration_rejected(ballistic, kw, match):
    tr = ballistic
    init = NavInit(tr.C_lb[0], tr.v_l[0], tr.r_l[0])
    with pytest.raises(ValueError, match=match):
        FederatedSession(tr.frame, tr.dtheta_b[:10], tr.dv_b[:10], tr.dt, init, FilterConfig(), None, **kw)
