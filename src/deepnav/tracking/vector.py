"""Vector tracking and a low-overhead channel bank for closed loops.

Pieces used by the deep-coupling engine :mod:`deepnav.deep`:

1. :class:`FastBank` -- the compiled multi-channel kernel of :mod:`deepnav.tracking.channel`
   called directly with parameters packed once and measurement sigmas taken from a table
   precomputed over C/N0 (``measurement_sigmas`` costs ~15 ms per call, which at 100 Hz
   over an 800-s flight would dominate). Same numbers as ``ChannelBank.run``.

2. Vector delay lock loop (VDLL) measurement formation, the centralized vector-tracking
   form: the code NCO of every channel is *set* from the navigation filter's predicted
   pseudorange at the start of each aiding interval and driven at the predicted code
   Doppler (``code_aiding='external'``, DLL gain ~0), so the only code feedback is through
   the filter. The measurement is the prediction plus the discriminator:

       rho_meas(t_k) = rho_NCO(t_k) + chip_m * mean_k(eps_hat)          [m]

   with eps_hat the unit-slope code discriminator (chips, eps = tau_signal - tau_replica,
   positive when the replica is early, i.e. the pseudorange prediction too short).
   Its noise is white from epoch to epoch (the NCO does not integrate it):
   ``sigma_rho = chip_m sqrt(sigma_disc^2(C/N0, T) / n_out)``. The carrier, in
   :mod:`deepnav.deep`: open, the vector FLL (``mode='vector'``, ``carrier_loop='open'``),
   or a first-order phase-only feedback with the phase as an accumulated-delta-range rate
   to the filter, the vector PLL (``mode='vector_pll'``, :mod:`deepnav.deep.adr`).

3. Federated fusion (Carlson's information sharing) is not here: the deep-coupling
   engine fuses local 38-state navigation filters with
   :class:`deepnav.estimation.federated.FederatedSession` (``filter='federated'``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepnav.tracking import _kernels as kn
from deepnav.tracking import theory
from deepnav.tracking.channel import (
    Aiding,
    LoopConfig,
    SignalTruth,
    measurement_sigmas,
    pack_params,
)

__all__ = [
    "FastBank",
    "vdll_pr_sigma_m",
]

_CN0_GRID = np.arange(5.0, 70.0001, 0.05)


@dataclass
class BankOutput:
    """One output epoch per channel (nch,): pr_m, prr_m_s (window mean), cn0_dbhz, lock,
    code_disc_chips, phase_disc_cyc, freq_disc_hz (window means), pr_sigma_m, prr_sigma_m_s,
    t (s)."""

    t: float
    pr_m: np.ndarray
    prr_m_s: np.ndarray
    cn0_dbhz: np.ndarray
    lock: np.ndarray
    code_disc_chips: np.ndarray
    phase_disc_cyc: np.ndarray
    pr_sigma_m: np.ndarray
    prr_sigma_m_s: np.ndarray
    freq_disc_hz: np.ndarray | None = None


def vdll_pr_sigma_m(config: LoopConfig, cn0_dbhz):
    """1-sigma (m) of the VDLL pseudorange ``rho_NCO + chip_m mean(eps_hat)`` over one output
    window of n_out intervals: ``chip_m sqrt(var_disc(C/N0, T) / n_out)`` (white)."""
    kind = "dot" if config.dll_disc == "dot" else "emlp"
    v = theory.dll_disc_var_chips2(np.maximum(np.asarray(cn0_dbhz, float), 10.0), config.T,
                                   config.spacing_chips, kind, config.bw_chips)
    return config.chip_m * np.sqrt(v / config.n_out)


class FastBank:
    """nch channels, one aiding interval per :meth:`step` (exactly one output epoch).

    ``configs``: a list of LoopConfig (same T, output rate); ``state`` (nch, NS) updated in
    place (None: all zeros, i.e. every channel idle until :meth:`reset_channel`). Each step
    consumes truth/aiding arrays of shape (n_out, nch)."""

    def __init__(self, configs, state: np.ndarray, rng: np.random.Generator):
        self.configs = list(configs)
        self.state = np.zeros((len(self.configs), kn.NS)) if state is None else state
        self.rng = rng
        c0 = self.configs[0]
        self.T, self.n_out, self.m_blk = c0.T, c0.n_out, c0.m_blk
        self.P, self.rtab = pack_params(self.configs)
        nch = len(self.configs)
        self._out = np.full((3, nch, kn.NO), np.nan)
        self._diag = np.zeros((0, nch, kn.NG))
        # sigma tables over C/N0, unique per config
        self._sig = []
        cache = {}
        for c in self.configs:
            if c not in cache:
                pr, prr = measurement_sigmas(c, _CN0_GRID)
                cache[c] = (pr, prr, vdll_pr_sigma_m(c, _CN0_GRID))
            self._sig.append(cache[c])

        self._tab = np.stack([np.stack(s) for s in self._sig])      # (nch, 3, G)
        self._rows = np.arange(nch)

    # ---- channel state (views into ``state``; the kernel's layout stays private)
    @property
    def phase_cyc(self) -> np.ndarray:
        """(nch,) carrier NCO phase at the start of the next interval, cycles."""
        return self.state[:, kn.S_TH]

    @property
    def delay_chips(self) -> np.ndarray:
        """(nch,) code NCO delay at the start of the next interval, chips."""
        return self.state[:, kn.S_TAU]

    def set_delay_chips(self, tau) -> None:
        """Set every channel's code NCO delay (vector DLL: the filter's prediction)."""
        self.state[:, kn.S_TAU] = tau

    @property
    def locked(self) -> np.ndarray:
        """(nch,) lock flags of the detectors."""
        return self.state[:, kn.S_LOCK] > 0.5

    @property
    def reinitialisations(self) -> np.ndarray:
        """(nch,) re-initialisations from the aiding performed by the kernel so far."""
        return self.state[:, kn.S_NREACQ].copy()

    def reset_channel(self, i: int, row: np.ndarray) -> None:
        """Replace channel i's state by ``row`` (NS,) from :func:`init_state` (counters zeroed)."""
        self.state[i] = row
        self.state[i, kn.S_NREACQ] = 0.0

    def sigmas(self, cn0_dbhz):
        """(pr_sigma (nch,), prr_sigma (nch,), vdll_pr_sigma (nch,)) at the C/N0 estimates
        (table lookup, 0.05 dB grid, NaN estimates -> 5 dB-Hz)."""
        x = np.asarray(cn0_dbhz, float)
        x = np.where(x == x, x, _CN0_GRID[0])                          # NaN -> grid start
        i = ((np.minimum(np.maximum(x, _CN0_GRID[0]), _CN0_GRID[-1]) - _CN0_GRID[0]) / 0.05 + 0.5).astype(np.int64)
        t = self._tab[self._rows, :, i]                               # (nch, 3)
        return t[:, 0], t[:, 1], t[:, 2]

    def step(self, truth: SignalTruth, aiding: Aiding) -> BankOutput:
        """Run n_out intervals of all channels (one output epoch)."""
        return self.step_arrays(truth.tau_chips, truth.phase_cyc, truth.doppler_hz, truth.cn0_dbhz,
                                truth.bit, aiding.doppler_hz, aiding.doppler_rate_hz_s,
                                aiding.code_doppler_chips_s, aiding.tau_chips)

    def step_arrays(self, tau, phase, fd, cn0, bit, a_f, a_fdot, a_cdop, a_tau) -> BankOutput:
        """:meth:`step` on plain C-contiguous float arrays (n_out, nch), in the order of
        SignalTruth (tau chips, phase cycles, Doppler Hz, C/N0 dB-Hz, bit) and Aiding
        (Doppler Hz, Doppler rate Hz/s, code Doppler chip/s, delay chips)."""
        out = self._out
        out[:] = np.nan
        nrow = kn.run_kernel(self.T, 1.0, self.n_out, self.m_blk, tau, phase, fd, cn0, bit,
                             a_f, a_fdot, a_cdop, a_tau, self.P, self.state,
                             self.rng, out, self._diag, self.rtab, kn.NO_EXT)
        if nrow != 1:
            raise RuntimeError(f"FastBank.step: expected one output epoch, got {nrow}")
        return self.epoch_output()

    def epoch_output(self) -> BankOutput:
        """The epoch the kernel last wrote into row 0 of the output buffer ``_out`` (also
        used by drivers that run the kernel interval by interval, ``deepnav.deep.samples``)."""
        o = self._out[0]
        prs, prrs, _ = self.sigmas(o[:, kn.O_CN0])
        return BankOutput(float(o[0, kn.O_T]), o[:, kn.O_PR].copy(), o[:, kn.O_PRR].copy(),
                          o[:, kn.O_CN0].copy(), o[:, kn.O_LOCK] > 0.5, o[:, kn.O_ECODE].copy(),
                          o[:, kn.O_EPH].copy(), prs, prrs, o[:, kn.O_EFREQ].copy())
