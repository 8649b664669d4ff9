"""Deep-coupling run parameters: the modes, :class:`DeepConfig` and the channel
:class:`~deepnav.tracking.channel.LoopConfig` of each mode (see :mod:`deepnav.deep`)."""
from __future__ import annotations

from dataclasses import dataclass

from ..tracking.channel import LoopConfig

MODES = ("unaided", "aided", "vector")
FILTERS = ("centralized", "federated")
NO_SIGNAL_DBHZ = -30.0


@dataclass(frozen=True)
class DeepConfig:
    """Deep-coupling run parameters (SI; bandwidths one-sided noise bandwidths, Hz)."""

    mode: str = "aided"                 # 'unaided' | 'aided' | 'vector'
    T: float | None = None              # coherent interval, s (None: 1 ms unaided, 10 ms aided/vector)
    aid_rate_hz: float = 100.0          # aiding = tracking output = filter epoch rate
    pll_bn_hz: float | None = None      # None: 15 Hz unaided, 3 Hz aided / vector
    pll_order: int = 3
    dll_bn_hz: float = 0.5
    spacing_chips: float = 1.0
    n_channels: int = 12
    t_end: float | None = None          # span [0, t_end] (None: scenario duration)
    cn0_offset_db: float = 0.0          # added to every satellite's link-budget C/N0
    js_db: float | None = None          # jammer-to-signal ratio, dB (None: no jammer)
    jammer_q: float = 1.5               # spectral separation factor (1.5 spread spectrum)
    settle_s: float = 1.0               # measurements withheld after (re)initialisation
    pullin_bn_hz: float | None = 10.0   # PLL bandwidth for the first pullin_s after (re)init
    pullin_s: float = 0.5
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

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f"DeepConfig.mode={self.mode!r}: one of {MODES}")
        if self.n_channels < 1:
            raise ValueError("DeepConfig.n_channels must be >= 1")
        if self.filter not in FILTERS:
            raise ValueError(f"DeepConfig.filter={self.filter!r}: one of {FILTERS}")
        if self.fed_groups < 1:
            raise ValueError("DeepConfig.fed_groups must be >= 1")
        if not self.fusion_period_s * self.aid_rate_hz >= 1.0 - 1e-9:
            raise ValueError("DeepConfig.fusion_period_s must be >= one aiding interval 1/aid_rate_hz")

    @property
    def T_s(self) -> float:
        if self.T is not None:
            return float(self.T)
        return 1e-3 if self.mode == "unaided" else 1e-2

    @property
    def bn_hz(self) -> float:
        if self.pll_bn_hz is not None:
            return float(self.pll_bn_hz)
        return 15.0 if self.mode == "unaided" else 3.0


def loop_config(cfg: DeepConfig) -> LoopConfig:
    """The channel LoopConfig of a mode (see module doc)."""
    base = dict(T=cfg.T_s, cn0_estimator="nwpr" if cfg.T_s <= 5e-3 else "moments", pll_order=cfg.pll_order, pll_bn_hz=cfg.bn_hz, dll_order=1,
                dll_bn_hz=cfg.dll_bn_hz, spacing_chips=cfg.spacing_chips,
                output_rate_hz=cfg.aid_rate_hz, reacquire=True)
    if cfg.mode == "unaided":
        return LoopConfig(carrier_aiding=False, code_aiding="carrier", **base)
    if cfg.mode == "aided":
        return LoopConfig(carrier_aiding=True, code_aiding="carrier", **base)
    base["dll_bn_hz"] = 1e-6            # VDLL: no scalar code loop (filter closes it)
    return LoopConfig(carrier_aiding=True, carrier_loop="open", code_aiding="external", **base)
