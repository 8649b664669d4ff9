"""Deep-coupling run parameters: the modes, :class:`DeepConfig` and the channel
:class:`~deepnav.tracking.channel.LoopConfig` of each mode (see :mod:`deepnav.deep`)."""
from __future__ import annotations

from dataclasses import dataclass

from ..tracking.channel import LoopConfig
from ..tracking.detectors import power_detector_threshold_dbhz, power_detector_window_s

MODES = ("unaided", "aided", "vector", "ultra", "vector_pll")
FILTERS = ("centralized", "federated")
VERDICTS = ("both", "truth", "detector")
NO_SIGNAL_DBHZ = -30.0
# design C/N0 of each mode's detectors (dB-Hz): the lowest C/N0 the mode is meant to track at,
# where the code-lock power detector must miss <= 1e-3 per decision (its window follows):
# unaided 30 and aided 24 (issue 12: aided >= 6 dB below the unaided 30.5), vector PLL 20 (its
# loops' truth threshold), ultra 15 (issue 12 target), vector 12 (3 dB above its loops' 8.9;
# not met even at 8 s: p_miss 3.7 % per decision, so it gets the longest window)
DESIGN_CN0_DBHZ = {"unaided": 30.0, "aided": 24.0, "vector_pll": 20.0, "ultra": 15.0, "vector": 12.0}


@dataclass(frozen=True)
class DeepConfig:
    """Deep-coupling run parameters (SI; bandwidths one-sided noise bandwidths, Hz)."""

    mode: str = "aided"                 # 'unaided' | 'aided' | 'vector' | 'ultra' | 'vector_pll'
    T: float | None = None              # coherent interval, s (None: 1 ms unaided, 10 ms aided/vector, 20 ms ultra)
    aid_rate_hz: float | None = None    # aiding = tracking output = filter epoch rate (None: 100 Hz, ultra 50 Hz)
    pll_bn_hz: float | None = None      # None: 15 Hz unaided, 3 Hz aided / vector / ultra
    pll_order: int = 3
    dll_bn_hz: float | None = None      # None: 0.5 Hz, ultra 0.05 Hz (carrier-aided; package doc)
    spacing_chips: float = 1.0
    n_channels: int = 12
    t_end: float | None = None          # span [0, t_end] (None: scenario duration)
    cn0_offset_db: float = 0.0          # added to every satellite's link-budget C/N0
    js_db: float | None = None          # jammer-to-signal ratio, dB (None: no jammer)
    jammer_q: float = 1.5               # spectral separation factor (1.5 spread spectrum)
    settle_s: float = 1.0               # measurements withheld after (re)initialisation
    pullin_bn_hz: float | None = 10.0   # PLL bandwidth for the first pullin_s after (re)init (capped, pullin_hz)
    pullin_s: float = 0.5
    pullin_bnt_max: float | None = None  # cap of the pull-in B_n T (None: aided 0.05, ultra 0.1; pullin_hz)
    aided_pullin: bool = True           # aided/ultra channels (re)initialised after initial_wide_s start at
                                        # the tracking bandwidth when the filter's predicted-Doppler sigma allows
                                        # (navigation-aided pull-in, package doc); False: always pullin_bn_hz first
    aided_pullin_rad: float = 0.26      # allowed peak phase transient of the narrow loop for a 3-sigma Doppler
                                        # step, rad (15 deg: the dynamic share of Kaplan's 45-deg Costas rule)
    initial_wide_s: float = 3.0         # all channels at pullin_bn_hz until the filter has converged
    assign_period_s: float = 1.0
    r_inflation: bool = True
    pr_sigma_floor_m: float = 0.3
    prr_sigma_floor_m_s: float = 0.02
    record: bool = True                 # keep per-epoch tracking histories
    filter: str = "centralized"         # 'centralized' | 'federated' (Carlson, see module doc)
    fed_groups: int = 4                 # federated: local filters (channel i -> local i mod G)
    fusion_period_s: float = 1.0        # federated: time between fusions (>= 1/aid_rate_hz)
    fed_reset: bool = True              # federated: fusion-reset mode (False: no-reset)
    stop_on_loss: bool = False          # end the run at the first counted loss of lock (studies)
    detector_losses: bool = True        # vector: a C/N0-detector drop counts as a loss of lock
    verdict: str = "both"               # loss of lock: 'truth' | 'detector' | 'both' (module doc)
    p_fa: float | None = None           # power detector designed for this false-alarm prob. per 1-s decision
                                        # (None: the loops' default C/N0 estimator and 20 dB-Hz threshold)
    detector_window_s: float | None = None  # code-lock power detector window, s (None: 1 s; with p_fa
                                        # designed per mode, detector_window)
    pld_tau_s: float | None = None      # phase-lock indicator smoothing time constant, s (None: per mode,
                                        # pld_time_constant_s); with p_fa its threshold is designed for
                                        # p_fa false alarms per second (pld_p_block)
    wipeoff: str = "estimated"          # ultra: data bits 'known' (pure PLL) or 'estimated' (Costas)
    known_disc: str = "linear"          # ultra, bits known: 'linear' Q / A_hat or 'atan2' phase discriminator
    adr_window_s: float = 0.1           # vector_pll: ADR fusion window (M = adr_window_s * rate_hz intervals)
    adr_sigma_floor_m_s: float = 1e-3   # vector_pll: floor of the ADR range-rate sigma (deep/adr.py)

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"DeepConfig.mode={self.mode!r}: one of {MODES}")
        if self.n_channels < 1:
            raise ValueError("DeepConfig.n_channels must be >= 1")
        if self.filter not in FILTERS:
            raise ValueError(f"DeepConfig.filter={self.filter!r}: one of {FILTERS}")
        if self.verdict not in VERDICTS:
            raise ValueError(f"DeepConfig.verdict={self.verdict!r}: one of {VERDICTS}")
        if self.wipeoff not in ("known", "estimated"):
            raise ValueError(f"DeepConfig.wipeoff={self.wipeoff!r}: one of ['known', 'estimated']")
        if self.known_disc not in ("linear", "atan2"):
            raise ValueError(f"DeepConfig.known_disc={self.known_disc!r}: one of ['linear', 'atan2']")
        if self.p_fa is not None and not 0.0 < self.p_fa < 1.0:
            raise ValueError(f"DeepConfig.p_fa={self.p_fa}: must be in (0, 1)")
        if self.detector_window_s is not None:
            n = self.detector_window_s / 0.02
            if not (n >= 1.0 - 1e-9 and abs(n - round(n)) < 1e-6):
                raise ValueError(f"DeepConfig.detector_window_s={self.detector_window_s}: a whole number of "
                                 "20-ms blocks")
        if self.pld_tau_s is not None and not self.pld_tau_s >= 0.02:
            raise ValueError(f"DeepConfig.pld_tau_s={self.pld_tau_s}: must be >= 0.02 s (one block)")
        if self.fed_groups < 1:
            raise ValueError("DeepConfig.fed_groups must be >= 1")
        if self.mode == "vector_pll":
            if abs(self.T_s * self.rate_hz - 1.0) > 1e-9:
                raise ValueError("DeepConfig(mode='vector_pll'): needs one coherent interval per aiding "
                                 "interval (T = 1/aid_rate_hz)")
            m = self.adr_window_s * self.rate_hz
            if abs(m - round(m)) > 1e-9 or round(m) < 2:
                raise ValueError("DeepConfig.adr_window_s must hold a whole number >= 2 of aiding intervals")
            if not self.adr_sigma_floor_m_s > 0.0:
                raise ValueError("DeepConfig.adr_sigma_floor_m_s must be > 0")
        if not self.fusion_period_s * self.rate_hz >= 1.0 - 1e-9:
            raise ValueError("DeepConfig.fusion_period_s must be >= one aiding interval 1/aid_rate_hz")

    @property
    def T_s(self) -> float:
        if self.T is not None:
            return float(self.T)
        return {"unaided": 1e-3, "ultra": 2e-2}.get(self.mode, 1e-2)

    @property
    def rate_hz(self) -> float:
        """Aiding = tracking output = filter epoch rate, Hz."""
        if self.aid_rate_hz is not None:
            return float(self.aid_rate_hz)
        return 50.0 if self.mode == "ultra" else 100.0

    @property
    def bn_hz(self) -> float:
        if self.pll_bn_hz is not None:
            return float(self.pll_bn_hz)
        return 15.0 if self.mode == "unaided" else 3.0

    @property
    def dll_hz(self) -> float:
        """Carrier-aided DLL noise bandwidth (ultra: 0.05 Hz, so that 3 sigma of the code error
        stays inside the 0.5-chip criterion at 15 dB-Hz: 0.057 chip, against 0.18 at 0.5 Hz)."""
        if self.dll_bn_hz is not None:
            return float(self.dll_bn_hz)
        return 0.05 if self.mode == "ultra" else 0.5

    @property
    def pullin_hz(self) -> float | None:
        """Pull-in PLL bandwidth, capped at B_n T = 0.05 for the Costas loops of the aided mode
        (measured: 10 Hz at T = 10 ms, B_n T = 0.1, runs away in frequency at 24-28 dB-Hz,
        5 Hz holds) and at 0.1/T for ultra (3rd-order loop stability; the known-bit pilot
        loops hold there to 15 dB-Hz)."""
        if self.pullin_bn_hz is None or self.mode not in ("ultra", "aided"):
            return self.pullin_bn_hz
        cap = self.pullin_bnt_max if self.pullin_bnt_max is not None else (0.1 if self.mode == "ultra" else 0.05)
        return min(self.pullin_bn_hz, cap / self.T_s)

    @property
    def detector_window(self) -> float:
        """Decision window of the code-lock detector (= the C/N0 estimate's window), s:
        ``detector_window_s``; else 1 s without ``p_fa``; with ``p_fa`` the shortest of 1, 2, 4,
        8 s at which the power detector misses a signal at the mode's design C/N0
        (``DESIGN_CN0_DBHZ``) with probability <= 1e-3 per decision
        (:func:`deepnav.tracking.detectors.power_detector_window_s`): 1 s unaided, aided and
        vector PLL, 4 s ultra, 8 s vector (its design point not met: p_miss 3.7 % there)."""
        if self.detector_window_s is not None:
            return float(self.detector_window_s)
        if self.p_fa is None:
            return 1.0
        return power_detector_window_s(self.T_s, self.p_fa, DESIGN_CN0_DBHZ[self.mode])

    @property
    def detector_threshold_dbhz(self) -> float:
        """C/N0 threshold of the code-lock detector, designed for ``p_fa`` false alarms per
        second (``p_fa * window`` per decision of its window; module doc)."""
        if self.p_fa is None:
            return 20.0
        w = self.detector_window
        return power_detector_threshold_dbhz(self.T_s, w, min(0.5, self.p_fa * w))

    @property
    def pld_time_constant_s(self) -> float:
        """Smoothing time constant of the phase-lock indicator, s. Without ``p_fa``: 0.1 s
        (ultra 1 s), the loops' historical setting with the fixed 0.5 threshold. With ``p_fa``
        (the designed detectors, package doc): unaided 0.5 s, aided / vector_pll 1 s, ultra 2 s --
        long enough that the threshold for ``p_fa`` per second sits well below the in-lock mean at
        the mode's operating C/N0 (per-block miss probability < 1e-6 for the scalar modes there),
        short enough that a lost carrier (indicator mean 0) is declared within ~1-2 tau, while the
        carrier-aided DLL still holds the code."""
        if self.pld_tau_s is not None:
            return float(self.pld_tau_s)
        if self.p_fa is None:
            return 1.0 if self.mode == "ultra" else 0.1
        return {"unaided": 0.5, "ultra": 2.0}.get(self.mode, 1.0)

    @property
    def pld_p_block(self) -> float | None:
        """False-alarm probability per 20-ms phase-lock decision: ``p_fa * 0.02`` (at most
        ``p_fa`` false alarms per second, union bound; tracking.detectors). None without p_fa."""
        return None if self.p_fa is None else self.p_fa * 0.02

    @property
    def pullin_cyc(self) -> float:
        """Half-range of the carrier-phase discriminator (cycles): Costas atan 1/4, atan2 1/2."""
        return 0.5 if (self.mode == "ultra" and self.wipeoff == "known") else 0.25


def loop_config(cfg: DeepConfig) -> LoopConfig:
    """The channel LoopConfig of a mode (see module doc)."""
    est = "power" if cfg.p_fa is not None else ("nwpr" if cfg.T_s <= 5e-3 else "moments")
    base = dict(T=cfg.T_s, cn0_estimator=est, pll_order=cfg.pll_order, pll_bn_hz=cfg.bn_hz, dll_order=1,
                dll_bn_hz=cfg.dll_hz, spacing_chips=cfg.spacing_chips, cn0_window_s=cfg.detector_window,
                cn0_lock_threshold_dbhz=cfg.detector_threshold_dbhz,
                output_rate_hz=cfg.rate_hz, reacquire=cfg.verdict != "truth",
                pld_tau_s=cfg.pld_time_constant_s, pld_p_fa=cfg.pld_p_block)
    if cfg.mode == "unaided":
        return LoopConfig(carrier_aiding=False, code_aiding="carrier", **base)
    if cfg.mode == "aided":
        return LoopConfig(carrier_aiding=True, code_aiding="carrier", **base)
    if cfg.mode == "ultra":
        # phase-lock indicator normalised by the power estimate (unbiased at any C/N0) and
        # smoothed over pld_time_constant_s, package doc
        base.update(pld_kind="pilot_norm" if cfg.wipeoff == "known" else "costas_norm")
        return LoopConfig(carrier_aiding=True, code_aiding="carrier",
                          pll_disc=(("pilot_linear" if cfg.known_disc == "linear" else "pilot")
                                    if cfg.wipeoff == "known" else "costas"), **base)
    base["dll_bn_hz"] = 1e-6            # VDLL: no scalar code loop (filter closes it)
    if cfg.mode == "vector_pll":
        # carrier NCO = filter aiding + a first-order phase-only feedback (no frequency
        # integrator: the filter closes the frequency loop); ADR measurement (deep/adr.py)
        base["pll_order"] = 1
        return LoopConfig(carrier_aiding=True, code_aiding="external", **base)
    return LoopConfig(carrier_aiding=True, carrier_loop="open", code_aiding="external", **base)
