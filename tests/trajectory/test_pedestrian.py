"""Pedestrian (Walk) legs: increments consistent with the kinematics (reference strapdown,
second order), step frequency and bounce amplitude in the specific force (closed form),
stops at rest, continuity across legs, attitude not pitching with the bounce, bad input."""
import math

import numpy as np
import pytest

from deepnav.attitude import euler_from_dcm_nb
from deepnav.constants import DEG
from deepnav.earth import dcm_en_ned
from deepnav.trajectory.segments import Straight, Walk, pedestrian_demo_segments, segment_truth

START = (40.0 * DEG, -105.0 * DEG, 1600.0, 30.0 * DEG)


def _ned_euler(tr):
    _, _, C_eb = tr.ecef()
    C_nb = np.einsum("nji,njk->nik", dcm_en_ned(tr.meta["lat"], tr.meta["lon"]), C_eb)
    return np.array([euler_from_dcm_nb(C) for C in C_nb]).T


def test_strapdown_reproduces_walk(strapdown_ref):
    """The reference strapdown on the walk's increments: error falls as dt^2 (100 -> 200 Hz),
    so f_b and w_ib_b are the derivatives of the position and attitude."""
    segs = [Straight(1.0), Walk(2.0, d_speed=1.4), Walk(4.0), Walk(2.0, d_heading=90 * DEG),
            Walk(2.0, d_speed=-1.4), Straight(1.0)]
    trs = [segment_truth(segs, *START, rate_hz=hz, bank="none") for hz in (100.0, 200.0)]
    e = [strapdown_ref(tr) for tr in trs]
    assert e[1][0] < 2e-3 and e[1][1] < 1e-3 and e[1][2] < 1e-6, e
    assert 3.0 < e[0][1] / e[1][1] < 5.0, e
    # continuity across legs and envelope ramps: the largest sample-to-sample change of the
    # specific force and rate halves with the interval (no step anywhere)
    jf = [np.abs(np.diff(tr.f_b, axis=0)).max() for tr in trs]
    jw = [np.abs(np.diff(tr.w_ib_b, axis=0)).max() for tr in trs]
    assert 1.8 < jf[0] / jf[1] < 2.2 and 1.8 < jw[0] / jw[1] < 2.2, (jf, jw)


def test_step_oscillation_closed_form():
    """Straight walk at 1.4 m/s: vertical specific force oscillates at step_hz with amplitude
    bounce w^2 (small-angle closed form), forward at surge w; no pitch from the bounce; side
    sway at step_hz / 2 with amplitude sway."""
    bounce, surge, sway, f = 0.02, 0.1, 2 * DEG, 2.0
    tr = segment_truth([Walk(20.0, step_hz=f, bounce=bounce, surge=surge, sway=sway)], *START,
                       speed0=1.4, rate_hz=100.0, bank="none")
    w = 2 * math.pi * f
    m = (tr.t > 1.0) & (tr.t < 19.0)                      # inside the envelope ramps
    fz = tr.f_b[m, 2] - np.median(tr.f_b[m, 2])
    fx = tr.f_b[m, 0]
    spec = np.abs(np.fft.rfft(fz))
    freqs = np.fft.rfftfreq(fz.size, 0.01)
    assert abs(freqs[np.argmax(spec)] - f) < 0.06
    assert abs(0.5 * (fz.max() - fz.min()) - bounce * w * w) < 0.05 * bounce * w * w
    assert abs(0.5 * (fx.max() - fx.min()) - surge * w) < 0.1 * surge * w
    roll, pitch, _ = _ned_euler(tr)
    assert np.abs(pitch).max() < 1e-9
    assert abs(np.abs(roll[m]).max() - sway) < 0.01 * sway
    h = tr.meta["h"][m] - START[2]
    assert abs(0.5 * (h.max() - h.min()) - bounce) < 0.15 * bounce


def test_demo_walk_stops_turns_continuity():
    segs, start = pedestrian_demo_segments()
    tr = segment_truth(segs, *start, rate_hz=100.0, bank="none")
    assert abs(tr.t[-1] - 120.0) < 1e-9
    v = tr.meta["speed"]
    # stops: at rest, specific force = gravity reaction only, no rotation but the Earth's
    for a, b in [(1.0, 9.0), (45.5, 52.5), (99.5, 119.0)]:
        m = (tr.t > a) & (tr.t < b)
        assert np.abs(v[m]).max() < 1e-9
        assert np.abs(np.linalg.norm(tr.f_b[m], axis=1) - np.linalg.norm(tr.f_b[m][0])).max() < 1e-6
        assert np.abs(tr.w_ib_b[m]).max() < 1e-4
    # tight turns: 90 deg in 2 s, 180 deg in 3 s (yaw rate up to 2.1 rad/s)
    assert 2.0 < np.abs(tr.w_ib_b[:, 2]).max() < 2.2
    assert abs(abs(((tr.meta["heading"][-1] - start[3]) / DEG + 180) % 360 - 180) - 180) < 1e-6   # +90 -180 -90


def test_bad_walk():
    with pytest.raises(ValueError, match="mean speed"):
        segment_truth([Walk(5.0)], *START, speed0=0.0)
    with pytest.raises(ValueError, match="step_hz"):
        segment_truth([Walk(5.0, step_hz=10.0)], *START, speed0=1.0)
