"""Simulated carrier phase of one satellite (issue 20): ambiguity per pass, PLL thermal
noise from C/N0, injected cycle slips and the receiver's loss-of-lock indicator.

Used by :func:`deepnav.gnss.observables.simulate_observables` (where the equation of the
whole measurement is written); this module draws the random part::

    lambda L = G + lambda (N_p + S_k) + v_phi           (m; L in cycles)

``G`` the deterministic part given by the caller (range, clocks, atmosphere), ``N_p`` an
integer drawn uniformly in [-:data:`AMBIGUITY_MAX_CYCLES`, +AMBIGUITY_MAX_CYCLES] at the
first epoch of each pass ``p`` (a pass: a run of consecutive visible epochs; a satellite
that reappears after a gap starts a new pass and a new ``N``), ``S_k`` the sum of the
slips injected in the pass up to and including epoch k, ``v_phi`` white Gaussian noise of
1-sigma, the standard PLL thermal-noise jitter (Kaplan & Hegarty, *Understanding GPS*,
carrier tracking loops)::

    sigma_phi = lambda / (2 pi) sqrt(B_L / (C/N0) (1 + 1 / (2 T C/N0)))   (m)

``B_L`` the one-sided loop noise bandwidth (Hz), ``T`` the coherent integration time (s),
``C/N0`` linear (Hz). White: the loop's own correlation time ``~1 / (4 B_L)`` is below the
measurement interval for rates up to ~10 Hz at ``B_L`` = 10 Hz. Not modelled: phase
multipath, oscillator phase noise and dynamic stress beyond the receiver clock, loss of
lock at low C/N0 (a slip happens only as drawn here).

Slips: at every visible epoch that is not the first of its pass, with probability
``slip_prob``, a slip of ``+-1`` cycle, or ``+-0.5`` cycle with probability
``slip_half_fraction`` (sign equally likely). LLI (RINEX bits): bit 0 (loss of lock) at
the first epoch of every pass and at an injected slip with probability
``slip_flag_fraction`` (0: every slip silent); bit 1 (half-cycle ambiguity unresolved)
from a half-cycle slip for ``half_cycle_epochs`` epochs (clipped to the pass; the phase
keeps the half cycle: the receiver's resolution clears the flag only).

Random numbers come from a generator of their own (:func:`phase_generator`), so
switching the carrier phase on leaves every other simulated number unchanged. Per
satellite, in this order and always of the same size ``n`` (whatever the visibility or
the slip settings, so changing ``slip_prob`` changes only the slips): 4 x n uniforms
(slip occurrence, size, sign, receiver flag), n integers (ambiguity candidates; the one
at a pass's first epoch is used), n standard normals (noise).
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np

from ..constants import C_LIGHT, F_B1I, F_L1

__all__ = ["AMBIGUITY_MAX_CYCLES", "PhaseModel", "phase_generator", "pll_sigma_m", "carrier_frequency_hz",
           "wavelength_m", "simulate_phase", "LLI_LOSS_OF_LOCK", "LLI_HALF_CYCLE"]

#: bound of the uniform integer ambiguity drawn per pass (cycles): +-1e6 cycles (+-190 km on
#: L1), so lambda L stays within a RINEX F14.3 field (1e10 cycles) on and near the Earth
AMBIGUITY_MAX_CYCLES = 1_000_000
LLI_LOSS_OF_LOCK, LLI_HALF_CYCLE = 1, 2
#: tag mixed into the seed of the phase generator (ASCII 'phas')
_STREAM_TAG = 0x70686173

#: carrier of the simulated signal per system: GPS L1 C/A, Galileo E1, QZSS L1, BeiDou B1I
_CARRIER_HZ = {"G": F_L1, "E": F_L1, "J": F_L1, "C": F_B1I}


@dataclass(frozen=True)
class PhaseModel:
    """Parameters of :func:`simulate_phase` (the module doc): ``bandwidth_hz`` B_L (Hz),
    ``integration_s`` T (s), ``slip_prob`` per satellite and epoch, ``slip_half_fraction``,
    ``slip_flag_fraction`` (probabilities), ``half_cycle_epochs`` (epochs)."""

    bandwidth_hz: float = 10.0
    integration_s: float = 0.02
    slip_prob: float = 0.0
    slip_half_fraction: float = 0.5
    slip_flag_fraction: float = 0.0
    half_cycle_epochs: int = 0


def carrier_frequency_hz(sat: str) -> float:
    """Carrier (Hz) of the simulated signal of satellite ``sat`` ('G05'). GLONASS (FDMA,
    a channel number per satellite) and other systems raise ValueError."""
    f = _CARRIER_HZ.get(sat[:1])
    if f is None:
        raise ValueError(f"carrier phase of {sat}: system {sat[:1]!r} not simulated (GPS, Galileo, "
                         "QZSS, BeiDou)")
    return f


def _state_bytes(obj) -> bytes:
    """A canonical byte string of a bit generator's state (nested dicts, ints, arrays)."""
    if isinstance(obj, dict):
        return b"{" + b"".join(str(k).encode() + b":" + _state_bytes(obj[k]) for k in sorted(obj)) + b"}"
    if isinstance(obj, np.ndarray):
        return str(obj.dtype).encode() + np.ascontiguousarray(obj).tobytes()
    return repr(obj).encode()


def phase_generator(rng: np.random.Generator) -> np.random.Generator:
    """A generator derived from the *current state* of ``rng`` without drawing from it
    (``rng`` is not advanced or modified): SHA-256 of the bit generator's state, with a
    fixed tag, seeds a new PCG64. The same ``rng`` state gives the same stream."""
    digest = hashlib.sha256(_state_bytes(rng.bit_generator.state)).digest()
    words = np.frombuffer(digest, dtype=np.uint32).tolist()
    return np.random.default_rng(np.random.SeedSequence(words + [_STREAM_TAG]))


def pll_sigma_m(cn0_dbhz, lam: float, bandwidth_hz: float, integration_s: float) -> np.ndarray:
    """PLL thermal-noise 1-sigma (m) at C/N0 ``cn0_dbhz`` (dB-Hz), wavelength ``lam`` (m),
    loop bandwidth ``bandwidth_hz`` (Hz), coherent integration ``integration_s`` (s)."""
    cn0 = 10.0 ** (np.asarray(cn0_dbhz, dtype=float) / 10.0)
    return lam / (2.0 * math.pi) * np.sqrt(bandwidth_hz / cn0 * (1.0 + 1.0 / (2.0 * integration_s * cn0)))


def simulate_phase(model: PhaseModel, rng: np.random.Generator, lam: float, geo_m, cn0_dbhz,
                   visible) -> dict:
    """Carrier phase columns of one satellite over n epochs (module doc).

    ``geo_m`` (n,) the deterministic part G (m), ``cn0_dbhz`` (n,), ``visible`` (n,) bool
    (tracked). Returns ``adr_m`` (lambda L, m), ``adr_sigma_m`` (m), ``lli`` (int8),
    ``slip_cycles`` (the slip injected at the epoch, cycles); NaN / 0 where not visible."""
    geo = np.asarray(geo_m, dtype=float)
    n = geo.size
    u = rng.random((4, n))
    amb = rng.integers(-AMBIGUITY_MAX_CYCLES, AMBIGUITY_MAX_CYCLES, size=n, endpoint=True)
    w = rng.standard_normal(n)
    vis = np.asarray(visible, dtype=bool)
    prev = np.concatenate(([False], vis[:-1]))
    start = vis & ~prev
    starts = np.flatnonzero(start)
    adr = np.full(n, np.nan)
    sigma = np.full(n, np.nan)
    lli = np.zeros(n, np.int8)
    slip = np.zeros(n)
    if starts.size == 0:
        return dict(adr_m=adr, adr_sigma_m=sigma, lli=lli, slip_cycles=slip)
    pid = np.maximum(np.cumsum(start) - 1, 0)
    size = np.where(u[1] < model.slip_half_fraction, 0.5, 1.0)
    hit = vis & ~start & (u[0] < model.slip_prob)
    slip[hit] = np.where(u[2][hit] < 0.5, -size[hit], size[hit])
    c = np.cumsum(slip)
    in_pass = c - c[starts][pid]                 # slips of the pass so far (none at its start)
    s = pll_sigma_m(cn0_dbhz, lam, model.bandwidth_hz, model.integration_s)
    adr[vis] = (geo + lam * (amb[starts][pid] + in_pass) + s * w)[vis]
    sigma[vis] = s[vis]
    lli[start] |= LLI_LOSS_OF_LOCK
    lli[hit & (u[3] < model.slip_flag_fraction)] |= LLI_LOSS_OF_LOCK
    if model.half_cycle_epochs > 0:
        nxt = np.concatenate((vis[1:], [False]))
        ends = np.flatnonzero(vis & ~nxt) + 1     # one past the last epoch of each pass
        for k in np.flatnonzero(hit & (np.abs(slip) == 0.5)):
            lli[k:min(k + model.half_cycle_epochs, ends[pid[k]])] |= LLI_HALF_CYCLE
    return dict(adr_m=adr, adr_sigma_m=sigma, lli=lli, slip_cycles=slip)


def wavelength_m(sat: str) -> float:
    """``c / f`` (m) of :func:`carrier_frequency_hz`."""
    return C_LIGHT / carrier_frequency_hz(sat)
