"""Carrier-phase content of checksum-valid u-blox RXM-RAWX frames that cannot be right
(issue 20): a phase beyond 1e10 cycles, a NaN phase flagged valid, a lock time that goes
back without a reset. Each is counted and stated on the one screening warning, the phase
is blanked (range, NaN) or its arc restarted (lock time), never taken as continuous; the
clean log gives no such remark."""
from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest

from .test_rel_ubx import rawx_frames, refit, ubx_path

_CP, _LOCK, _TRK = 8, 24, 30          # offsets inside a 32-byte RAWX block


def _blocks(frame: bytes):
    nmeas = frame[6 + 11]
    return [6 + 16 + 32 * j for j in range(nmeas)]


def _read(path):
    from deepnav.gnss.ubx import read_ubx
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        log = read_ubx(path)
    from deepnav.gnss.ubx_screen import UbxScreeningWarning
    return log, [str(x.message) for x in w if issubclass(x.category, UbxScreeningWarning)]


def _phase_block(f, want_lock_ms=0.0):
    """First block of frame ``f`` with cpValid and lock time above ``want_lock_ms``."""
    for b in _blocks(f):
        if f[b + _TRK] & 2 and struct.unpack_from("<H", f, b + _LOCK)[0] > want_lock_ms:
            return b
    raise AssertionError("no phase block")


def _cell(log, f, b):
    from deepnav.gnss.ubx import SIGNALS
    gnss, sv, sig = f[b + 20], f[b + 21], f[b + 22]
    sys_, code = SIGNALS[(gnss, sig)]
    return f"{sys_}{sv:02d}", "L" + code


def test_clean_log_has_no_phase_remark(rel):
    log, w = _read(ubx_path(rel))
    assert w == [] and "phase_out_of_range" not in log.stats
    assert "lock_time_inconsistent" not in log.stats


def test_phase_out_of_range_and_nan_counted(rel, tmp_path):
    data = ubx_path(rel).read_bytes()
    s, e = rawx_frames(data)[150]
    f = bytearray(data[s:e])
    bs = [b for b in _blocks(f) if f[b + _TRK] & 2]
    struct.pack_into("<d", f, bs[0] + _CP, 3e12)
    struct.pack_into("<d", f, bs[1] + _CP, float("nan"))
    p = tmp_path / "walk.ubx"
    p.write_bytes(data[:s] + refit(f) + data[e:])
    log, w = _read(p)
    assert len(w) == 1 and "walk.ubx" in w[0], w
    assert f"1 carrier phase(s) beyond 1e+10 cycles dropped (first in the epoch at byte {s})" in w[0]
    assert "1 carrier phase" in w[0].split("non-finite measurements dropped:")[1]
    assert log.stats["phase_out_of_range"] == 1
    for b in bs[:2]:
        sat, code = _cell(log, f, b)
        assert np.isnan(log.obs.obs[code][150, log.obs.sat_index(sat)])


def test_lock_time_going_back_restarts_the_arc(rel, tmp_path):
    """Lock time 5 s lower at epoch 200 (no reset: 4.75 s > the 0.25 s elapsed): counted
    there and at epoch 201 (grows 5.25 s in 0.25 s), both flagged loss of lock."""
    data = ubx_path(rel).read_bytes()
    s, e = rawx_frames(data)[200]
    f = bytearray(data[s:e])
    b = _phase_block(f, 20000)
    lk = struct.unpack_from("<H", f, b + _LOCK)[0]
    struct.pack_into("<H", f, b + _LOCK, lk - 5000)
    p = tmp_path / "walk.ubx"
    p.write_bytes(data[:s] + refit(f) + data[e:])
    clean, _ = _read(ubx_path(rel))
    log, w = _read(p)
    sat, code = _cell(log, f, b)
    j = log.obs.sat_index(sat)
    assert len(w) == 1 and "2 lock time(s) inconsistent" in w[0] and f"{sat} {code}" in w[0], w
    assert log.stats["lock_time_inconsistent"] == 2
    assert clean.obs.lli[code][200, j] & 1 == 0 and clean.obs.lli[code][201, j] & 1 == 0
    assert log.obs.lli[code][200, j] & 1 == 1 and log.obs.lli[code][201, j] & 1 == 1
    assert log.obs.obs[code][200, j] == clean.obs.obs[code][200, j]


@pytest.mark.parametrize("lock,prev,dt,bad", [
    (200.0, 30000.0, 250.0, False),      # reset between the epochs: loss of lock, consistent
    (29000.0, 30000.0, 250.0, True),     # went back, no reset possible
    (30250.0, 30000.0, 250.0, False),    # normal growth
    (31000.0, 30000.0, 250.0, True),     # grew 1 s in 0.25 s
    (64500.0, 64500.0, 250.0, False),    # saturated
    (64500.0, 64400.0, 250.0, False),    # reaching the cap
    (5000.0, np.nan, 250.0, False),      # first epoch of the signal
])
def test_lock_time_rule(lock, prev, dt, bad):
    from deepnav.gnss.ubx_screen import lock_time_inconsistent
    assert bool(lock_time_inconsistent(np.array([lock]), np.array([prev]), np.array([dt]))[0]) is bad
