"""Monte Carlo of the hand-held walk preset (pedestrian legs, MEMS IMU, 4-5 satellites):
20 seeded runs; no divergence (integrity monitor), the filter never worse than single-point
positioning on the same satellites (3-D rms against the truth), navigation NEES inside its
chi-square band."""
import numpy as np
import pytest

from deepnav import pipeline as P
from deepnav.analysis.consistency import chi2_bounds, error_state, nees
from deepnav.analysis.montecarlo import run_seed
from deepnav.estimation.integrity import IntegrityConfig, monitor_epochs, spp_invariant
from deepnav.gnss.preprocess import dense_epochs
from deepnav.gnss.spp import SppConfig, solve_spp
from deepnav.scenarios.config import load_scenario

RUNS = 20


def _spp_same_satellites(sim, ep):
    """The receiver's SPP restricted to the satellites the filter used at each epoch."""
    sc = sim.scenario
    week0, sow, sats, pr, prr, k = dense_epochs(sim.obs)
    keep = k >= 1
    pr, prr, sow, k = pr[keep].copy(), prr[keep].copy(), sow[keep], k[keep]
    assert np.array_equal(k, ep.idx)
    pr[~ep.ok] = np.nan
    prr[~ep.ok] = np.nan
    err = sc.gnss.errors
    cfg = SppConfig(iono=err.iono, tropo=err.tropo, el_mask=0.0, systems=sc.gnss.systems,
                    sigma_a_m=err.pr_sigma_m, sigma_b_m=0.0, sigma_eph_m=0.0, prr_sigma_m_s=err.prr_sigma_m_s)
    return solve_spp(week0, sow, sats, pr, sim.nav, cfg, prr=prr), k


@pytest.mark.slow
def test_walk_monte_carlo():
    sc = load_scenario("walk")
    assert sc.duration == 120.0 and sc.imu_rate == 100.0 and sc.imu_grade == "mems"
    seeds = [run_seed(sc.seed, i) for i in range(RUNS)]     # the runs of `deepnav montecarlo walk --runs 20`
    nees_runs, rows = [], []
    for i, s in enumerate(seeds):
        sim = P.simulate(sc, s)
        res, ep = P.estimate(sim, s)
        nsat = ep.ok.sum(1)
        assert nsat.min() == 4 and nsat.max() == 5
        err = P.compute_errors(sim, res)
        L = res.layout
        e = error_state(err, res, res.P_idx)
        nees_runs.append(nees(e, res.P_hist, np.r_[L.pos, L.vel, L.att]))
        # integrity: no divergence (windowed rejection rate and NIS)
        n_rej = 2 * nsat - res.nmeas
        ev = monitor_epochs(res.meas_idx * sim.truth.dt, res.nis, res.nmeas, n_rej, IntegrityConfig())
        assert not ev, (i, [x.as_dict() for x in ev[:3]])
        # never worse than SPP of the same data (same satellites), against the truth
        spp, k = _spp_same_satellites(sim, ep)
        j = np.searchsorted(res.out_idx, k)
        ok = (j < len(res.out_idx)) & spp.valid
        ok[ok] &= res.out_idx[j[ok]] == k[ok]
        assert ok.mean() > 0.95
        r_e, _, _ = sim.truth.ecef()
        inv = spp_invariant(res.r[j[ok]], spp.r_e[ok], r_e[k[ok]])
        assert inv["ok"], (i, inv)
        rows.append((inv["filter_rms_m"], inv["spp_rms_m"]))
    rows = np.array(rows)
    # the filter is far better than SPP with 4-5 satellites, not marginally
    assert np.all(rows[:, 0] < 0.25 * rows[:, 1]), rows
    # consistency: mean navigation NEES over the runs and the run inside the 95 % band of
    # the 20-run average of a chi-square(9) (the project's convention, README)
    m = np.mean(nees_runs)
    lo, hi = chi2_bounds(9, RUNS)
    assert lo <= m <= hi, (m, lo, hi)
