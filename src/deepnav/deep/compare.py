"""Sample-level correlators against the correlator model in the closed deep loop: the
agreement table of ``deepnav deep --source samples`` (docs/deep.md, "Sample source on the
command line"), and the prediction it is judged against.

One scenario, one simulation, one tracking-noise seed, one mode; the run is made twice,
with the correlator-level model (``source=None``) and with a
:class:`~deepnav.deep.samples.SampleSource`, and compared over ``t > t_from`` (after the
pull-in, the wide initial loops and the C/N0 estimator's settling).

Predicted C/N0 difference (samples minus model, dB) for the channel tracking satellite s
(the statement of tests/deep/test_deep_samples.py and docs/signals.md):

    d_s = -10 log10(1 + kappa sum_{i != s} C_i / N0) - L_q(bits),   kappa = 2 / (3 R_c)

The first term is the multiple-access interference (MAI) of every other visible satellite
in the IF (the model has none; BPSK-R(1) spectral separation coefficient, the Q = 1.5 of
``tracking.correlator.jammed_cn0_dbhz``), averaged over the compared epochs; ``L_q`` the
quantisation loss: 1 bit 1.96 dB (2/pi, theory), 2 bits 0.55 dB (theory at the optimum
threshold), 4 bits 0.07 dB and 8 / 16 bits 0.00 dB (measured, docs/signals.md), float 0.
Jitter: rms over channels of each channel's standard deviation (the phase error is
relative to one noisy sample at the end of settling, so per-channel means differ);
ratio = samples / model. Units: dB, dB-Hz, cycles, m, m/s; times s from the run start.
"""
from __future__ import annotations

import numpy as np

from ..constants import CA_CHIP_RATE

__all__ = ["KAPPA_BPSK1", "QUANT_LOSS_DB", "mai_loss_db", "jitter", "source_agreement", "error_rms"]

KAPPA_BPSK1 = 1.0 / (1.5 * CA_CHIP_RATE)     # s: spectral separation coefficient, BPSK-R(1) on itself
                                              # (Q = 1.5 of tracking.correlator.jammed_cn0_dbhz)
QUANT_LOSS_DB = {None: 0.0, 1: 1.96, 2: 0.55, 4: 0.07, 8: 0.0, 16: 0.0}


def mai_loss_db(sim, r, m) -> np.ndarray:
    """Predicted C/N0 loss (dB, >= 0) from MAI per channel of run ``r`` over the epochs
    ``m`` (bool over r's epochs): mean of 10 log10(1 + kappa sum_{i != s} C_i/N0) with C_i
    the linear C/N0 (Hz) of every satellite visible in ``sim.table`` (module doc)."""
    tb = sim.table
    jj = np.nonzero(m)[0]
    c = 10.0 ** (0.1 * np.where(tb.visible, tb.cn0_dbhz, -99.0))[jj]
    own = np.take_along_axis(c, r.sat[jj].astype(np.int64), 1)
    return 10.0 * np.log10(1.0 + (c.sum(1, keepdims=True) - own) * KAPPA_BPSK1).mean(0)


def jitter(x) -> float:
    """rms over channels (columns) of each channel's standard deviation over time (rows)."""
    return float(np.sqrt(np.mean(np.nanvar(np.asarray(x, float), 0))))


def error_rms(r, t_from: float) -> tuple[float, float]:
    """Navigation error rms of a deep run over t >= t_from: (|position| m, |velocity| m/s)."""
    e = r.errors
    me = e["t"] >= t_from
    if not me.any():
        return float("nan"), float("nan")
    return (float(np.sqrt(np.mean(np.sum(e["pos"][me] ** 2, 1)))),
            float(np.sqrt(np.mean(np.sum(e["vel"][me] ** 2, 1)))))


def source_agreement(sc, source, mode: str = "aided", seed: int = 1, t_end: float = 8.0,
                     t_from: float = 4.5, progress=None) -> dict:
    """Model against ``source`` on scenario ``sc`` over [0, t_end] (module doc): per
    satellite the mean C/N0 estimate of both runs, their difference and the predicted
    one; phase / pseudorange / range-rate jitter of both and their ratios; losses, slips,
    wall time. The simulation is ``simulate_deep(sc, seed, t_end + 1)``, the tracking noise
    ``seed`` in both runs. Channels whose satellite changes within the window are left out
    of the per-satellite rows (``channels_excluded``)."""
    from .config import DeepConfig
    from .loop import run_deep
    from .simulation import simulate_deep
    if not t_end > t_from:
        raise ValueError(f"source_agreement: t_end {t_end} s must exceed t_from {t_from} s")
    sim = simulate_deep(sc, seed, t_end=t_end + 1.0)   # the run ends inside the table
    cfg = DeepConfig(mode=mode, t_end=t_end)
    runs = {}
    for name, src in (("model", None), ("samples", source)):
        runs[name] = run_deep(sim, cfg, seed=seed, source=src)
        if progress:
            progress()
    rm, rs = runs["model"], runs["samples"]
    m = rm.t > t_from
    same = bool(np.array_equal(rm.sat[m], rs.sat[m]))
    lq = QUANT_LOSS_DB[getattr(source, "bits", None)]
    mai = mai_loss_db(sim, rm, m)
    sats, excluded = {}, 0
    for c in range(rm.sat.shape[1]):
        sm_, ss_ = rm.sat[m, c], rs.sat[m, c]
        if sm_.size == 0 or sm_[0] < 0 or np.any(sm_ != sm_[0]) or np.any(ss_ != sm_[0]):
            excluded += 1
            continue
        a, b = float(np.nanmean(rm.cn0_est[m, c])), float(np.nanmean(rs.cn0_est[m, c]))
        sats[str(rm.sats[int(sm_[0])])] = {
            "cn0_model_dbhz": a, "cn0_samples_dbhz": b, "diff_db": b - a,
            "predicted_diff_db": float(-(mai[c] + lq)), "mai_loss_db": float(mai[c]),
            "phase_jitter_ratio": float(np.nanstd(rs.dphi_cyc[m, c]) / np.nanstd(rm.dphi_cyc[m, c]))}
    d = np.array([v["diff_db"] for v in sats.values()])
    p = np.array([v["predicted_diff_db"] for v in sats.values()])
    out = {"mode": mode, "seed": int(seed), "window_s": [float(t_from), float(t_end)],
           "fs_hz": float(source.fs), "fif_hz": float(source.fif), "bits": source.bits,
           "quantisation_loss_db": lq, "same_allocation": same, "channels_excluded": excluded,
           "satellites": sats,
           "cn0_diff_mean_db": float(d.mean()) if d.size else float("nan"),
           "predicted_diff_mean_db": float(p.mean()) if p.size else float("nan")}
    for key, attr in (("phase", "dphi_cyc"), ("pr", "pr_err_m"), ("prr", "prr_err_m_s")):
        jm, js = jitter(getattr(rm, attr)[m]), jitter(getattr(rs, attr)[m])
        out[f"{key}_jitter"] = {"model": jm, "samples": js, "ratio": js / jm}
    for name, r in runs.items():
        pos, vel = error_rms(r, t_from)
        out[name] = {"reacq": int(r.n_reacq), "slips": int(r.n_slips), "lock_kept": bool(r.lock_kept),
                     "pos_err_rms_m": pos, "vel_err_rms_m_s": vel, "wall_s": float(r.wall_s)}
    return out
