"""Compiled measurement epoch of the engine loop (private): the antenna point, the rows
of each measurement kind, the batch update, the constraint scalars. A measurement kind
is a ``MeasBatch.mode`` and a rows function that fills ``w.Ha`` (columns ``w.aidx``,
the measured-state subspace of :func:`._steps.make_work`), the residuals ``w.nu_b``,
the variances ``w.R_b`` and the output slot ``w.slot`` (``channel + M * kind``) of each
scalar, and returns the number of rows; :func:`epoch_update` runs the batch update on
them (docs/engine.md)."""
from __future__ import annotations

from numba import njit

from ..ins._kernels import quat_to_dcm_nb
from ._slots import CLK_LO, ISB_HI, ISB_LO, Q_HI, Q_LO, R_HI, R_LO, V_HI, V_LO, WLAST_HI, WLAST_LO
from ._update_kernels import batch_update, joseph_scalar, lever_att_row
from .constraints import nhc_row, zaru_row, zupt_row
from .measurements import tight_predict_k_nb


@njit(cache=True, inline="always")
def antenna_point(geo, nav_s, lever_b, w):
    """Antenna position/velocity in the nav frame: ``r_a = r + C l``, ``v_a = v + C (w_eb_b x l)``
    (``w.a_n`` = C l, m; ``w.r_a, w.v_a``); without a lever arm ``r_a = r``, ``v_a = v``."""
    r = nav_s[R_LO:R_HI]
    v = nav_s[V_LO:V_HI]
    a_n, r_a, v_a, C, w_eb, wl = w.a_n, w.r_a, w.v_a, w.C, w.w_eb, w.wl
    if w.has_lever:
        w_last = nav_s[WLAST_LO:WLAST_HI]
        w_ie_n = geo.w_ie_n
        quat_to_dcm_nb(nav_s[Q_LO:Q_HI], C)
        for i in range(3):
            a_n[i] = C[i, 0] * lever_b[0] + C[i, 1] * lever_b[1] + C[i, 2] * lever_b[2]
        if geo.frame_id == 1:
            # w_eb_b = w_ib_b - C^T w_ie_e
            for i in range(3):
                w_eb[i] = w_last[i] - (C[0, i] * w_ie_n[0] + C[1, i] * w_ie_n[1] + C[2, i] * w_ie_n[2])
        else:
            for i in range(3):
                w_eb[i] = w_last[i]
        wl[0] = w_eb[1] * lever_b[2] - w_eb[2] * lever_b[1]
        wl[1] = w_eb[2] * lever_b[0] - w_eb[0] * lever_b[2]
        wl[2] = w_eb[0] * lever_b[1] - w_eb[1] * lever_b[0]
        for i in range(3):
            w.va_n[i] = C[i, 0] * wl[0] + C[i, 1] * wl[1] + C[i, 2] * wl[2]
            r_a[i] = r[i] + a_n[i]
            v_a[i] = v[i] + w.va_n[i]
    else:
        for i in range(3):
            r_a[i] = r[i]
            v_a[i] = v[i]


@njit(cache=True, inline="always")
def tight_rows(km, meas, nav_s, w):
    """Mode 1: pseudorange ``pr - (rho + cdt + isb[sys])`` (row u, 1 on the clock, 1 on the
    system's ISB state) and rate ``prr - (rho_dot + cddt)`` (row [hr, kf u], 1 on the
    drift) per usable channel, at the antenna (with the lever's attitude columns)."""
    clk0 = nav_s[CLK_LO]
    clk1 = nav_s[CLK_LO + 1]
    isb = nav_s[ISB_LO:ISB_HI]
    Ha, u, hr, hatt, a_n = w.Ha, w.u, w.hr, w.hatt, w.a_n
    na, ic0, M = w.na, w.ic0, meas.M
    mm = 0
    for m in range(M):
        if not meas.ok[km, m]:
            continue
        rho, rdot, kf = tight_predict_k_nb(w.r_a, w.v_a, clk0, clk1, meas.sat_pos[km, m], meas.sat_vel[km, m],
                                           u, hr)
        sy = meas.sys_idx[km, m]
        if sy > 0:
            rho += isb[sy]
        if meas.pr_sig[km, m] > 0.0:
            for i in range(na):
                Ha[mm, i] = 0.0
            for i in range(3):
                Ha[mm, i] = u[i]
            if w.has_lever:
                lever_att_row(u, a_n, hatt)
                for i in range(3):
                    Ha[mm, 6 + i] = hatt[i]
            Ha[mm, ic0] = 1.0
            if w.isb_col[sy] >= 0:
                Ha[mm, w.isb_col[sy]] = 1.0
            w.nu_b[mm] = meas.pr[km, m] - rho
            w.R_b[mm] = meas.pr_sig[km, m] ** 2
            w.slot[mm] = m
            mm += 1
        if meas.prr_sig[km, m] > 0.0:
            for i in range(na):
                Ha[mm, i] = 0.0
            for i in range(3):
                Ha[mm, i] = hr[i]
                Ha[mm, 3 + i] = kf * u[i]
            if w.has_lever:
                lever_att_row(hr, a_n, hatt)
                for i in range(3):
                    Ha[mm, 6 + i] = hatt[i]
            Ha[mm, ic0 + 1] = 1.0
            w.nu_b[mm] = meas.prr[km, m] - rdot
            w.R_b[mm] = meas.prr_sig[km, m] ** 2
            w.slot[mm] = M + m
            mm += 1
    return mm


@njit(cache=True, inline="always")
def loose_whitened_rows(km, meas, nav_s, w):
    """Mode 2 without attitude columns: whitened fixes ``loose_sig[km] = W`` (6x6, W cov W^T
    = I); row c is the unit-variance scalar ``W_c (z - [r, v]) = -W_c [dr, dv] + noise``
    into ``w.Hl`` (columns ``w.aidx_l``)."""
    r = nav_s[R_LO:R_HI]
    v = nav_s[V_LO:V_HI]
    ls, lz, Hl, M = meas.loose_sig, meas.loose_z, w.Hl, meas.M
    mm = 0
    for c in range(6):
        wsum = 0.0
        for i in range(6):
            wsum += abs(ls[km, c, i])
        if wsum == 0.0:
            continue
        val = 0.0
        for i in range(6):
            Hl[mm, i] = -ls[km, c, i]
            val += ls[km, c, i] * (lz[km, i] - (r[i] if i < 3 else v[i - 3]))
        w.nu_b[mm] = val
        w.R_b[mm] = 1.0
        w.slot[mm] = (c % 3) + M * (c // 3)
        mm += 1
    return mm


@njit(cache=True, inline="always")
def loose_whitened_antenna_rows(km, meas, w):
    """Mode 2 with attitude columns: whitened fixes at the antenna,
    ``z - [r_a, v_a] = -[dr + a x phi, dv] + noise``; ``w . (a x phi) = (w x a) . phi``."""
    ls, lz, Ha, a_n, M = meas.loose_sig, meas.loose_z, w.Ha, w.a_n, meas.M
    mm = 0
    for c in range(6):
        wsum = 0.0
        for i in range(6):
            wsum += abs(ls[km, c, i])
        if wsum == 0.0:
            continue
        for i in range(w.na):
            Ha[mm, i] = 0.0
        val = 0.0
        for i in range(6):
            wci = ls[km, c, i]
            Ha[mm, i] = -wci
            if i < 3:
                val += wci * (lz[km, i] - w.r_a[i])
            else:
                val += wci * (lz[km, i] - w.v_a[i - 3])
        if w.has_lever:
            # w . (a x phi) = (w x a) . phi, w = W_c[0:3]
            w0, w1, w2 = ls[km, c, 0], ls[km, c, 1], ls[km, c, 2]
            Ha[mm, 6] = -(w1 * a_n[2] - w2 * a_n[1])
            Ha[mm, 7] = -(w2 * a_n[0] - w0 * a_n[2])
            Ha[mm, 8] = -(w0 * a_n[1] - w1 * a_n[0])
        w.nu_b[mm] = val
        w.R_b[mm] = 1.0
        w.slot[mm] = (c % 3) + M * (c // 3)
        mm += 1
    return mm


@njit(cache=True, inline="always")
def loose_diag_rows(km, meas, w):
    """Mode 3: per-component fixes at the antenna, sigma_c = ``loose_sig[km, c, c]``;
    position rows ``-(dr + [a x] phi)_c``, velocity rows ``-dv_c``."""
    ls, lz, Ha, a_n, M = meas.loose_sig, meas.loose_z, w.Ha, w.a_n, meas.M
    mm = 0
    for c in range(6):
        sc = ls[km, c, c]
        if sc <= 0.0:
            continue
        for i in range(w.na):
            Ha[mm, i] = 0.0
        if c < 3:
            Ha[mm, c] = -1.0
            if w.wide:
                # -(a x phi)_c = -([a x] phi)_c
                if c == 0:
                    Ha[mm, 7] = a_n[2]
                    Ha[mm, 8] = -a_n[1]
                elif c == 1:
                    Ha[mm, 6] = -a_n[2]
                    Ha[mm, 8] = a_n[0]
                else:
                    Ha[mm, 6] = a_n[1]
                    Ha[mm, 7] = -a_n[0]
            w.nu_b[mm] = lz[km, c] - w.r_a[c]
        else:
            Ha[mm, c] = -1.0
            w.nu_b[mm] = lz[km, c] - w.v_a[c - 3]
        w.R_b[mm] = sc ** 2
        w.slot[mm] = (c % 3) + M * (c // 3)
        mm += 1
    return mm


@njit(cache=True, inline="always")
def constraint_updates(km, cons, geo, st, ix, tun, Tc_last, nis_k, cnt, w):
    """ZUPT / ZARU / NHC scalars of epoch ``km`` (bit mask ``cons.kind[km]``), sequential
    Joseph updates gated like the GNSS rows, added to the epoch's ``nis_k`` and ``cnt``
    (in this order: the sums are those of the single loop). Returns them."""
    nav_s, P, x = st.nav_s, st.P, st.x
    v = nav_s[V_LO:V_HI]
    w_last = nav_s[WLAST_LO:WLAST_HI]
    C, hidx, hval = w.C, w.hidx, w.hval
    ck = cons.kind[km]
    quat_to_dcm_nb(nav_s[Q_LO:Q_HI], C)
    for a in range(8):
        nh = 0
        nu = 0.0
        Rc = 0.0
        if a < 3 and (ck & 1) != 0:
            nh, nu = zupt_row(a, v, ix.ivel, hidx, hval)
            Rc = cons.sig[0] ** 2
        elif 3 <= a < 6 and (ck & 2) != 0:
            nh, nu = zaru_row(a - 3, C, w_last, geo.w_ie_n, ix.pidx, ix.iatt, hidx, hval)
            Rc = cons.sig[1] ** 2 + tun.qpsd[ix.iatt] / Tc_last
        elif a >= 6 and (ck & 4) != 0:
            nh, nu = nhc_row(a - 5, C, v, ix.ivel, ix.iatt, hidx, hval)
            Rc = cons.sig[2] ** 2
        if nh == 0:
            continue
        res, Sc, okc = joseph_scalar(P, x, hidx, hval, nh, nu, Rc, w.Ph, w.Kg, tun.gate)
        cons.res[km, a] = res
        cons.var[km, a] = Sc
        cons.acc[km, a] = okc
        if okc:
            cnt += 1
            nis_k += res * res / Sc
    return nis_k, cnt


@njit(cache=True, inline="always")
def epoch_update(km, geo, st, ix, tun, meas, cons, ep, Tc_last, w):
    """Measurement epoch ``km``: the rows of the batch's kind at the antenna, the batch
    update (gate, Huber weighting), the innovation store, then the constraint scalars.
    Returns (nis, accepted count) of the epoch."""
    nav_s, P, x = st.nav_s, st.P, st.x
    mode, M = meas.mode, meas.M
    nis_k = 0.0
    cnt = 0
    mm = 0
    antenna_point(geo, nav_s, tun.lever_b, w)
    if mode == 1:
        mm = tight_rows(km, meas, nav_s, w)
        nis_k, cnt = batch_update(P, x, w.aidx, w.Ha, w.nu_b, w.R_b, mm, tun.gate, w.res_b, w.s_b, w.ok_b,
                                  tun.huber_k)
    elif mode == 2 and not w.wide:
        mm = loose_whitened_rows(km, meas, nav_s, w)
        nis_k, cnt = batch_update(P, x, w.aidx_l, w.Hl, w.nu_b, w.R_b, mm, tun.gate, w.res_b, w.s_b, w.ok_b,
                                  tun.huber_k)
    elif mode == 2:
        mm = loose_whitened_antenna_rows(km, meas, w)
        nis_k, cnt = batch_update(P, x, w.aidx, w.Ha, w.nu_b, w.R_b, mm, tun.gate, w.res_b, w.s_b, w.ok_b,
                                  tun.huber_k)
    elif mode == 3:
        mm = loose_diag_rows(km, meas, w)
        nis_k, cnt = batch_update(P, x, w.aidx, w.Ha, w.nu_b, w.R_b, mm, tun.gate, w.res_b, w.s_b, w.ok_b,
                                  tun.huber_k)
    store_innovations(km, mm, M, ep, w)
    if cons.kind[km] != 0:
        nis_k, cnt = constraint_updates(km, cons, geo, st, ix, tun, Tc_last, nis_k, cnt, w)
    return nis_k, cnt


@njit(cache=True, inline="always")
def store_innovations(km, mm, M, ep, w):
    """Residual, predicted variance and gate flag of the ``mm`` batch rows into the
    (channel, kind) cells of epoch ``km`` (``slot = channel + M kind``)."""
    for a in range(mm):
        ch = w.slot[a] % M
        kind = w.slot[a] // M
        ep.innov[km, ch, kind] = w.res_b[a]
        ep.innov_s[km, ch, kind] = w.s_b[a]
        ep.accepted[km, ch, kind] = w.ok_b[a]
