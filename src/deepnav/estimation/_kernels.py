"""Compiled filter engine loop (private). The loop is cut into compiled steps
(:mod:`._steps`: nominal step, covariance propagation, feedback, stores;
:mod:`._epoch`: the measurement epoch) working on the named bundles of
:mod:`._bundles`, the nominal-state slots named in :mod:`._slots`; its update
primitives are in ``_update_kernels``. The equations are documented in
:mod:`deepnav.estimation.error_model` (F, Q), :mod:`deepnav.estimation.measurements`
(h, H) and :mod:`deepnav.estimation.engine` (loop, feedback); the kernels only
implement them, exploiting the sparsity of F and of each H row."""
from __future__ import annotations

from numba import njit

from ..ins._kernels import comp_mats
from ._bundles import (Constraints, EpochOut, FilterState, Geometry, ImuInput, MeasBatch,  # noqa: F401 (re-exported)
                       Outputs, Recording, StateIndex, Tuning)
from ._epoch import epoch_update
from ._slots import C_OUT, C_POUT, C_SACC, P_HI, P_LO, TACC
from ._steps import covariance_step, feedback_step, make_work, nominal_step, record_nominal, store_output
from ._update_kernels import (_inv_small, apply_feedback, batch_update, joseph_scalar,  # noqa: F401 (re-exported)
                              lever_att_row, phi_step, propagate_cov)


@njit(cache=True)
def run_filter(geo, imu, st, ix, tun, meas, cons, ep, out, rec, k_start, k_end):
    """The engine loop over IMU samples ``k_start..k_end`` (inclusive); see engine.py for
    the algorithm. Re-entrant: the whole filter state lives in ``st`` (``FilterState``:
    ``nav_s`` slots of :mod:`._slots`, ``cnt_s``, ``P``, ``x``, ``Phi``), updated in place,
    so a run can be cut into chunks (deep coupling). Returns the number of measurement
    epochs of ``meas`` processed.

    Bundles (:mod:`._bundles`): ``geo`` Geometry, ``imu`` ImuInput (``dts`` empty: every
    interval ``T``, then ``Tc = s_acc T``), ``ix`` StateIndex, ``tun`` Tuning (gate,
    huber_k, closed loop, lever arm, record), ``meas`` MeasBatch (mode 1 tight, 2 loose
    whitened, 3 loose diagonal), ``cons`` Constraints (ZUPT 1, ZARU 2, NHC 4: sequential
    scalar Joseph updates after the epoch's batch update, before the feedback), ``ep``
    EpochOut, ``out`` Outputs, ``rec`` Recording (``tun.record``: at each epoch P^-, P^+,
    Phi, dx and the corrected nominal). Inter-system biases: the pseudorange of system
    ``sys`` is predicted ``rho + isb[sys]`` and its row has a 1 in state ``ix.isb_s[sys]``.
    Block ``gyro_g_sens`` (``ix.pidx[27:36]``): the raw rate increment is first corrected
    ``dtheta_m - G_g_hat dv_c``, the feedback adds ``eps_G`` to G_g_hat, ``out.g`` receives
    G_g_hat at each output row."""
    nav_s, cnt_s, P = st.nav_s, st.cnt_s, st.P
    K = meas.idx.shape[0]
    w = make_work(P.shape[0], meas.M, ix, tun)
    comp_mats(nav_s[P_LO:P_HI], w.Ag, w.Aa)
    cov_steps = imu.cov_steps
    Tc_last = imu.T
    s_acc = cnt_s[C_SACC]  # IMU samples since the last covariance propagation
    t_acc = nav_s[TACC]    # their total duration (irregular sampling)
    jo = cnt_s[C_OUT]      # next output slot
    jp = cnt_s[C_POUT]     # next full-covariance output slot
    km = 0                 # next measurement epoch of this call
    npout = out.pidx.shape[0]
    nout = out.idx.shape[0]
    for k in range(k_start, k_end + 1):
        if k > 0:
            Tk = nominal_step(k, geo, imu, st, w)
            s_acc += 1
            t_acc += Tk
        has_meas = km < K and meas.idx[km] == k
        has_out = jo < nout and out.idx[jo] == k
        # covariance epochs: every cov_steps samples since the last one, the grid k = j cov_steps
        # (the default output grid) and the measurement epochs; an output row off this
        # grid records the nominal state and the last propagated covariance
        if s_acc > 0 and (s_acc >= cov_steps or has_meas or k % cov_steps == 0):
            Tc_last = covariance_step(geo, imu, st, ix, tun, s_acc, t_acc, w)
            s_acc = 0
            t_acc = 0.0
        if has_meas:
            if tun.record:
                rec.Pm[km] = P
                rec.Phi[km] = st.Phi
            nis_k, cnt = epoch_update(km, geo, st, ix, tun, meas, cons, ep, Tc_last, w)
            ep.nis[km] = nis_k
            ep.nmeas[km] = cnt
            if tun.record:
                rec.dx[km] = st.x
                rec.Pp[km] = P
            if tun.closed_loop and cnt > 0:
                feedback_step(st, ix, w)
            if tun.record:
                record_nominal(km, st, rec)
            km += 1
        if has_out:
            store_output(jo, st, out)
            jo += 1
        if jp < npout and out.pidx[jp] == k:
            out.P[jp] = P
            jp += 1
    cnt_s[C_SACC] = s_acc
    cnt_s[C_OUT] = jo
    cnt_s[C_POUT] = jp
    nav_s[TACC] = t_acc
    return km
