"""IF samples of the project's own scenario (the paper's flight, deep-loop signal table):
the generator reproduces the correlator model's truth and acquisition finds it."""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.signals.acquisition import GPS_CA, AcqConfig, acquire
from deepnav.signals.frontend import Recording
from deepnav.signals.generator import quantize, synthesize, truth_from_table

FS, FIF, T = 5.0e6, 1.25e6, 1e-3


@pytest.fixture(scope="module")
def sim():
    from deepnav.deep import simulate_deep
    from deepnav.scenarios.config import load_scenario
    return simulate_deep(load_scenario("paper"), seed=3, t_end=1.0)


def test_paper_scenario_if_acquired(sim):
    """20 ms of 2-bit IF at t = 0.5 s of the paper flight: every visible GPS satellite is
    detected, none of the others; code phases within 0.05 chip of -tau (mod 1023) and
    Dopplers within 5 Hz of the table's."""
    rng = np.random.default_rng(0)
    prns, truth = truth_from_table(sim.table, 0.5, 0.02, T)
    assert len(prns) >= 5
    rec = Recording(quantize(synthesize(truth, prns, FS, FIF, T, rng), 2, FS), FS, FIF)
    others = tuple(p for p in range(1, 33) if p not in prns)[:4]
    res = acquire(rec, AcqConfig(noncoherent=10, prns=tuple(prns) + others, doppler_max_hz=6000.0))
    n = len(prns)
    assert res.detected[:n].all() and not res.detected[n:].any()
    fd = truth.doppler_hz[0]
    tau0 = truth.tau_chips[0] + fd / GPS_CA.carrier_hz * GPS_CA.chip_rate * 0.5 * T
    dcp = np.mod(res.code_phase_chips[:n] + tau0 + 511.5, 1023) - 511.5
    assert np.all(np.abs(dcp) < 0.05), dcp
    # the refined Doppler averages the 20 ms: compare with the mean over the window
    assert np.all(np.abs(res.doppler_hz[:n] - truth.doppler_hz.mean(axis=0)) < 5.0)
    cn0 = truth.cn0_dbhz[0]
    assert np.all(np.abs(res.cn0_dbhz[:n] - (cn0 - 0.7)) < 2.0), (res.cn0_dbhz[:n], cn0)
