"""Signal/correlator model and (aided) code and carrier tracking loops.

Conventions (all modules): SI units, arrays (K, nch) with the channel axis last;
correlator outputs in units of unit noise variance per component (A = sqrt(2 C/N0 T));
code error eps = tau_signal - tau_replica (chips; > 0: replica early); phase error
dphi = phase_signal - phase_replica (cycles); Doppler f_D = -rhodot / lambda.

Modules: ``codes`` (C/A, B1I generators), ``correlator`` (E/P/L model, jamming, data
bits), ``discriminators`` (DLL/PLL/FLL, lock detectors, C/N0 estimators),
``loopfilters`` (Kaplan coefficients), ``theory`` (jitter and dynamic-stress formulas,
discrete-loop noise gains), ``channel`` (configuration, truth/aiding inputs, the compiled
multi-channel run, measurements), ``reference`` (the plain-Python channel the kernel is tested
against), ``demo`` (aided vs unaided).
"""
from deepnav.tracking.channel import (
                                      Aiding,
                                      ChannelBank,
                                      LoopConfig,
                                      SignalTruth,
                                      TrackingOutput,
                                      aiding_from_range,
                                      init_state,
                                      init_state_from_truth,
                                      run_channels,
                                      truth_from_range,
)

__all__ = ["Aiding", "ChannelBank", "LoopConfig", "SignalTruth", "TrackingOutput", "aiding_from_range",
           "init_state", "init_state_from_truth", "run_channels", "truth_from_range"]
