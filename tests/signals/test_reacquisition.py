"""Navigation-aided search windows and reacquisition after a 10-s outage at 7 g."""
from __future__ import annotations

import numpy as np
import pytest

from deepnav.constants import C_LIGHT, F_L1
from deepnav.signals.acquisition import AcqConfig, acquire, detection_threshold
from deepnav.signals.reacquisition import reacquisition_study, search_window, window_sigmas


def test_window_from_covariance():
    u = np.array([0.0, 0.6, 0.8])
    P = np.diag([4.0, 9.0, 16.0])                              # m^2
    sp, sf = window_sigmas(u, P, 0.25 * np.eye(3), sigma_clock_m=3.0, sigma_drift_m_s=0.0)
    assert sp == pytest.approx(np.sqrt(0.36 * 9 + 0.64 * 16 + 9.0) / (C_LIGHT / 1.023e6))
    assert sf == pytest.approx(0.5 / (C_LIGHT / F_L1))
    cfg = search_window(1022.5, 1234.0, np.diag([sp ** 2, (400.0) ** 2]), doppler_step_hz=250.0)
    assert cfg.doppler_max_hz == 1750.0                         # 4 x 400 Hz rounded up to whole bins
    assert cfg.code_halfwidth_chips == 1.0                      # floor of one chip
    assert cfg.code_center_chips == pytest.approx(1022.5)


def test_smaller_window_lowers_threshold_same_pfa():
    full = detection_threshold(1e-3, 10, 35 * 4092)
    small = detection_threshold(1e-3, 10, 8)
    assert small < 0.7 * full             # 25.9 against 39.3 (normalised units, K = 10)


def test_code_window_restricts_the_search(rng):
    """Pure noise: the window's peak lies inside it; with a strong signal outside the window
    nothing is detected (a windowed search never reports a cell outside its window)."""
    from deepnav.signals.frontend import Recording
    from deepnav.signals.generator import synthesize
    from deepnav.tracking.channel import truth_from_range
    fs, T = 4.092e6, 1e-3
    rho = 2.2e7 + 100.0 * T * np.arange(11)
    truth = truth_from_range(rho[:, None], np.array([48.0]), T)
    rec = Recording(synthesize(truth, [5], fs, 1.023e6, T, rng).astype(np.float32), fs, 1.023e6)
    cp = (-truth.tau_chips[0, 0]) % 1023
    f = truth.doppler_hz[0, 0]
    hit = acquire(rec, AcqConfig(prns=(5,), doppler_center_hz=f, doppler_max_hz=0.0, code_center_chips=cp,
                                 code_halfwidth_chips=2.0))
    assert hit.detected[0] and abs((hit.code_phase_chips[0] - cp + 511.5) % 1023 - 511.5) < 0.2
    miss = acquire(rec, AcqConfig(prns=(5,), doppler_center_hz=f, doppler_max_hz=0.0,
                                  code_center_chips=(cp + 300.0) % 1023, code_halfwidth_chips=2.0))
    assert not miss.detected[0]
    assert abs((miss.code_phase_chips[0] - cp - 300.0 + 511.5) % 1023 - 511.5) <= 2.0 + 1e-9


@pytest.mark.slow
def test_aided_reacquires_faster_after_outage_at_7g():
    """33 dB-Hz, 10-s outage at 7 g (Doppler moves 3.6 kHz): the aided 8-cell window
    (nav sigma 10 m / 0.5 m/s) reacquires every trial within 30 ms; the unaided 35-bin,
    full-code search (135036 cells) needs longer and misses some within 200 ms."""
    rows = reacquisition_study(cn0_list=(33.0,), trials=6, seed=3, max_dwells=20)
    aided, unaided = rows
    assert aided["aided"] and not unaided["aided"]
    assert aided["reacquired"] == 1.0 and aided["max_s"] <= 0.03
    assert unaided["median_s"] > 2 * aided["median_s"]
    assert aided["cells"] < 20 and unaided["cells"] > 100000


def test_false_alarm_rate_on_noise():
    """Pure complex white noise at 2 samples a chip, 3 Doppler bins: over 300 searches the
    stated P_fa = 0.05 per search is not exceeded (the threshold treats the N_cells as
    independent: conservative for correlated neighbours) and not absurdly conservative."""
    from deepnav.signals.frontend import Recording
    rng = np.random.default_rng(42)
    fs, K = 2.046e6, 4
    n = int(fs * 1e-3) * K
    alarms = 0
    for _ in range(300):
        x = (rng.standard_normal(n) + 1j * rng.standard_normal(n)).astype(np.complex64)
        rec = Recording(x, fs, 0.0)
        r = acquire(rec, AcqConfig(noncoherent=K, prns=(7,), doppler_max_hz=500.0, p_fa=0.05))
        alarms += int(r.detected[0])
    assert alarms <= 0.05 * 300 + 2 * np.sqrt(0.05 * 0.95 * 300), alarms       # <= 22
    print(f"false alarms {alarms}/300 at P_fa 0.05")
    assert alarms >= 3                                                           # not absurdly conservative
