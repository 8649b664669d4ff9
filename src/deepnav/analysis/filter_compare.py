"""EKF against the sigma-point (unscented) filter on the same simulated runs."""
from __future__ import annotations

import time

import numpy as np

from ..estimation.engine import FilterConfig, run_filter
from ..estimation.ukf import UkfConfig, run_ukf

__all__ = ["compare_ekf_ukf"]


def compare_ekf_ukf(sc, seeds, ukf: UkfConfig = UkfConfig(), cfg: FilterConfig | None = None) -> dict:
    """EKF and UKF on the same simulated runs of scenario ``sc`` (one run per seed).

    Returns ``{"seeds": [...], "claims": {"ekf": [dict per seed], "ukf": [...]},
    "wall_s": {"ekf": [...], "ukf": [...]}, "ukf_stats": [UkfStats], "diff": [dict per
    seed]}`` with the claim metrics of :func:`deepnav.analysis.claims.claim_metrics`
    ``{key: (max |error|, max 3-sigma)}`` and, in ``diff``, per run the largest
    |UKF - EKF| of position (m), velocity (m/s), attitude (rad) over the run and the
    ratio UKF/EKF of the final position and yaw sigmas.

    """
    from .. import pipeline as Pl
    from .claims import claim_metrics
    cfg = cfg or sc.filter
    out = {"seeds": list(seeds), "claims": {"ekf": [], "ukf": []}, "wall_s": {"ekf": [], "ukf": []},
           "ukf_stats": [], "diff": []}
    for s in seeds:
        sim = Pl.simulate(sc, s)
        g = Pl.seed_streams(s)
        epochs = Pl.receiver_epochs(sim)
        init = Pl.initial_state(sim, g["init"], epochs)
        args = (sim.truth.frame, sim.imu.dtheta_b, sim.imu.dv_b, sim.truth.dt, init, cfg, sc.imu, epochs)
        t0 = time.perf_counter()
        re = run_filter(*args)
        out["wall_s"]["ekf"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ru, st = run_ukf(*args, ukf=ukf, return_stats=True)
        out["wall_s"]["ukf"].append(time.perf_counter() - t0)
        out["ukf_stats"].append(st)
        for name, r in (("ekf", re), ("ukf", ru)):
            out["claims"][name].append(claim_metrics(Pl.compute_errors(sim, r), r))
        L = cfg.layout
        ee, eu = Pl.compute_errors(sim, re), Pl.compute_errors(sim, ru)
        out["diff"].append({
            "pos_m": float(np.abs(ru.r - re.r).max()),
            "vel_m_s": float(np.abs(ru.v - re.v).max()),
            "att_rad": float(np.abs(eu["att"] - ee["att"]).max()),
            "sig_pos_ratio": float(np.linalg.norm(ru.sigma[-1, L.pos]) / np.linalg.norm(re.sigma[-1, L.pos])),
            "sig_yaw_ratio": float(ru.sigma[-1, L.start("att") + 1] / re.sigma[-1, L.start("att") + 1]),
        })
    return out
