"""Compiled measurement epoch of the engine loop (private): the antenna point, the rows
of each measurement kind, the batch update, the constraint scalars. A measurement kind
is a ``MeasBatch.mode`` and a rows function that fills the dense row block ``Ha``
(columns ``Work.aidx``, the measured-state subspace of :func:`._steps.make_work`), the
residuals ``nu_b``, the variances ``R_b`` and the output slot ``slot``
(``channel + M * kind``) of each scalar, and returns the number of rows;
:func:`epoch_update` runs the batch update on them (docs/engine.md). Plain array
arguments, unpacked once by the loop (see :mod:`._steps`)."""
from __future__ import annotations

import numpy as np
from numba import njit

from ..ins._kernels import quat_to_dcm_nb
from ._update_kernels import joseph_scalar, lever_att_row
from .constraints import nhc_row, zaru_row, zupt_row
from .measurements import tight_predict_k_nb


@njit(cache=True, inline="always")
def antenna_point(frame_id, w_ie_n, q, v, r, w_last, lever_b, has_lever, C, a_n, va_n, r_a, v_a, w_eb, wl):
    """Antenna position/velocity in the nav frame: ``r_a = r + C l``, ``v_a = v + C (w_eb_b x l)``
    (``a_n`` = C l, m; ``w_eb_b`` body rate w.r.t. the Earth, rad/s); without a lever arm
    ``r_a = r``, ``v_a = v``."""
    if has_lever:
        quat_to_dcm_nb(q, C)
        for i in range(3):
            a_n[i] = C[i, 0] * lever_b[0] + C[i, 1] * lever_b[1] + C[i, 2] * lever_b[2]
        if frame_id == 1:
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
            va_n[i] = C[i, 0] * wl[0] + C[i, 1] * wl[1] + C[i, 2] * wl[2]
            r_a[i] = r[i] + a_n[i]
            v_a[i] = v[i] + va_n[i]
    else:
        for i in range(3):
            r_a[i] = r[i]
            v_a[i] = v[i]


@njit(cache=True, inline="always")
def tight_rows(km, M, ok, sat_pos, sat_vel, pr, prr, pr_sig, prr_sig, sys_idx, clk, isb, r_a, v_a, a_n,
               has_lever, na, ic0, isb_col, Ha, nu_b, R_b, slot, u, hr, hatt):
    """Mode 1: pseudorange ``pr - (rho + cdt + isb[sys])`` (m; row u, 1 on the clock, 1 on
    the system's ISB state) and rate ``prr - (rho_dot + cddt)`` (m/s; row [hr, kf u], 1 on
    the drift) per usable channel, at the antenna (with the lever's attitude columns)."""
    mm = 0
    for m in range(M):
        if not ok[km, m]:
            continue
        rho, rdot, kf = tight_predict_k_nb(r_a, v_a, clk[0], clk[1], sat_pos[km, m], sat_vel[km, m], u, hr)
        sy = sys_idx[km, m]
        if sy > 0:
            rho += isb[sy]
        if pr_sig[km, m] > 0.0:
            for i in range(na):
                Ha[mm, i] = 0.0
            for i in range(3):
                Ha[mm, i] = u[i]
            if has_lever:
                lever_att_row(u, a_n, hatt)
                for i in range(3):
                    Ha[mm, 6 + i] = hatt[i]
            Ha[mm, ic0] = 1.0
            if isb_col[sy] >= 0:
                Ha[mm, isb_col[sy]] = 1.0
            nu_b[mm] = pr[km, m] - rho
            R_b[mm] = pr_sig[km, m] ** 2
            slot[mm] = m
            mm += 1
        if prr_sig[km, m] > 0.0:
            for i in range(na):
                Ha[mm, i] = 0.0
            for i in range(3):
                Ha[mm, i] = hr[i]
                Ha[mm, 3 + i] = kf * u[i]
            if has_lever:
                lever_att_row(hr, a_n, hatt)
                for i in range(3):
                    Ha[mm, 6 + i] = hatt[i]
            Ha[mm, ic0 + 1] = 1.0
            nu_b[mm] = prr[km, m] - rdot
            R_b[mm] = prr_sig[km, m] ** 2
            slot[mm] = M + m
            mm += 1
    return mm


@njit(cache=True, inline="always")
def tdcp_rows(km, M, mm, ok, sat_pos, sat_prev, dadr, dadr_sig, broken, clk, clr, clc, r_a, a_n, has_lever, na,
              ic0, cl_col, Ha, nu_b, R_b, slot, u, hatt):
    """TDCP rows (layout block ``clone``), appended after row ``mm`` of the epoch's batch.
    Per channel with ``dadr_sig > 0``: the corrected phase change since the clone's epoch
    (m) against ``rho_k(r_a) - rho_c(r_c) + cdt - cdt_c`` with ``rho_k = |s_k - r_a|``,
    ``rho_c = |s_prev - r_c|`` (satellite positions of each epoch, nav frame, Earth rotation
    in them as for the pseudorange)::

        nu = dadr - (rho_k - rho_c + cdt - cdt_c)
           = u_k . dr_a + d(cdt) - u_c . dr_c - d(cdt_c) + v,   u = (s - r) / |s - r|

    (``dr = r_hat - r``, clock residual true - estimated, as the pseudorange rows): row
    ``u_k`` on pos (and the lever's attitude columns), +1 on cdt, ``-u_c`` on the clone
    position, -1 on the clone clock; variance ``dadr_sig^2``; output slot ``2M + m``. The
    inter-system bias is not in the row: constant over one interval (its random walk,
    ``FilterConfig.isb_rw``, is 0 by default). A channel ``broken`` (the screen found a slip
    since the clone epoch) gives no row. Returns the new row count."""
    for m in range(M):
        sg = dadr_sig[km, m]
        if sg <= 0.0 or not ok[km, m] or broken[m]:
            continue
        s0 = sat_pos[km, m, 0] - r_a[0]
        s1 = sat_pos[km, m, 1] - r_a[1]
        s2 = sat_pos[km, m, 2] - r_a[2]
        dk = (s0 * s0 + s1 * s1 + s2 * s2) ** 0.5
        c0 = sat_prev[km, m, 0] - clr[0]
        c1 = sat_prev[km, m, 1] - clr[1]
        c2 = sat_prev[km, m, 2] - clr[2]
        dc = (c0 * c0 + c1 * c1 + c2 * c2) ** 0.5
        for i in range(na):
            Ha[mm, i] = 0.0
        u[0] = s0 / dk
        u[1] = s1 / dk
        u[2] = s2 / dk
        for i in range(3):
            Ha[mm, i] = u[i]
        if has_lever:
            lever_att_row(u, a_n, hatt)
            for i in range(3):
                Ha[mm, 6 + i] = hatt[i]
        Ha[mm, ic0] = 1.0
        Ha[mm, cl_col] = -c0 / dc
        Ha[mm, cl_col + 1] = -c1 / dc
        Ha[mm, cl_col + 2] = -c2 / dc
        Ha[mm, cl_col + 3] = -1.0
        nu_b[mm] = dadr[km, m] - (dk - dc + clk[0] - clc[0])
        R_b[mm] = sg * sg
        slot[mm] = 2 * M + m
        mm += 1
    return mm


@njit(cache=True)
def tdcp_screen(km, M, mm0, mm, Ha, nu_b, R_b, slot, na, k_mad, floor_m, broken, innov, innov_s, accepted):
    """In-filter slip test of the TDCP rows ``mm0..mm-1`` of epoch ``km`` before the update:
    the prior residuals minus their median (the clock difference common to all rows),
    ``|nu_j - med| > max(k_mad 1.4826 MAD, floor_m + k_mad sqrt(R_j))`` flags row j as a
    cycle slip the receiver-side tests missed (a half cycle is 9.5 cm on L1). Needs 4 rows.
    Flagged rows leave the batch (the ones after them move up), are stored as rejected
    (residual, ``R``, not accepted) in kind 2 of ``innov``, and their channel is marked
    ``broken`` until the next clone. Returns the new row count.

    Why not the chi-square gate alone: a row's prior variance ``S`` carries the clock
    difference over the interval (a TCXO: cm over 0.25 s), common to all rows, which hides
    a half cycle on one of them; the median removes it."""
    n = mm - mm0
    if n < 4:
        return mm
    v = np.empty(n)
    for a in range(n):
        v[a] = nu_b[mm0 + a]
    med = np.median(v)
    dev = np.empty(n)
    for a in range(n):
        dev[a] = abs(v[a] - med)
    mad = 1.4826 * np.median(dev)
    out = mm0
    for a in range(n):
        i = mm0 + a
        thr = max(k_mad * mad, floor_m + k_mad * np.sqrt(R_b[i]))
        if dev[a] > thr:
            ch = slot[i] % M
            innov[km, ch, 2] = nu_b[i]
            innov_s[km, ch, 2] = R_b[i]
            accepted[km, ch, 2] = False
            broken[ch] = True
            continue
        if out != i:
            for c in range(na):
                Ha[out, c] = Ha[i, c]
            nu_b[out] = nu_b[i]
            R_b[out] = R_b[i]
            slot[out] = slot[i]
        out += 1
    return out


@njit(cache=True, inline="always")
def loose_whitened_rows(km, M, lz, ls, r, v, Hl, nu_b, R_b, slot):
    """Mode 2 without attitude columns: whitened fixes ``ls[km] = W`` (6x6, W cov W^T = I);
    row c is the unit-variance scalar ``W_c (z - [r, v]) = -W_c [dr, dv] + noise`` into
    ``Hl`` (columns ``Work.aidx_l``)."""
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
        nu_b[mm] = val
        R_b[mm] = 1.0
        slot[mm] = (c % 3) + M * (c // 3)
        mm += 1
    return mm


@njit(cache=True, inline="always")
def loose_whitened_antenna_rows(km, M, lz, ls, r_a, v_a, a_n, has_lever, na, Ha, nu_b, R_b, slot):
    """Mode 2 with attitude columns: whitened fixes at the antenna,
    ``z - [r_a, v_a] = -[dr + a x phi, dv] + noise``; ``w . (a x phi) = (w x a) . phi``."""
    mm = 0
    for c in range(6):
        wsum = 0.0
        for i in range(6):
            wsum += abs(ls[km, c, i])
        if wsum == 0.0:
            continue
        for i in range(na):
            Ha[mm, i] = 0.0
        val = 0.0
        for i in range(6):
            wci = ls[km, c, i]
            Ha[mm, i] = -wci
            if i < 3:
                val += wci * (lz[km, i] - r_a[i])
            else:
                val += wci * (lz[km, i] - v_a[i - 3])
        if has_lever:
            # w . (a x phi) = (w x a) . phi, w = W_c[0:3]
            w0, w1, w2 = ls[km, c, 0], ls[km, c, 1], ls[km, c, 2]
            Ha[mm, 6] = -(w1 * a_n[2] - w2 * a_n[1])
            Ha[mm, 7] = -(w2 * a_n[0] - w0 * a_n[2])
            Ha[mm, 8] = -(w0 * a_n[1] - w1 * a_n[0])
        nu_b[mm] = val
        R_b[mm] = 1.0
        slot[mm] = (c % 3) + M * (c // 3)
        mm += 1
    return mm


@njit(cache=True, inline="always")
def loose_diag_rows(km, M, lz, ls, r_a, v_a, a_n, wide, na, Ha, nu_b, R_b, slot):
    """Mode 3: per-component fixes at the antenna, sigma_c = ``ls[km, c, c]`` (m, m/s);
    position rows ``-(dr + [a x] phi)_c``, velocity rows ``-dv_c``."""
    mm = 0
    for c in range(6):
        sc = ls[km, c, c]
        if sc <= 0.0:
            continue
        for i in range(na):
            Ha[mm, i] = 0.0
        if c < 3:
            Ha[mm, c] = -1.0
            if wide:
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
            nu_b[mm] = lz[km, c] - r_a[c]
        else:
            Ha[mm, c] = -1.0
            nu_b[mm] = lz[km, c] - v_a[c - 3]
        R_b[mm] = sc ** 2
        slot[mm] = (c % 3) + M * (c // 3)
        mm += 1
    return mm


@njit(cache=True, inline="always")
def store_innovations(km, mm, M, slot, res_b, s_b, ok_b, innov, innov_s, accepted):
    """Residual, predicted variance and gate flag of the ``mm`` batch rows into the
    (channel, kind) cells of epoch ``km`` (``slot = channel + M kind``)."""
    for a in range(mm):
        ch = slot[a] % M
        kind = slot[a] // M
        innov[km, ch, kind] = res_b[a]
        innov_s[km, ch, kind] = s_b[a]
        accepted[km, ch, kind] = ok_b[a]


@njit(cache=True, inline="always")
def constraint_updates(km, ck, cons, q, v, w_last, w_ie_n, P, x, pidx, ivel, iatt, qpsd, gate, Tc_last, nis_k,
                       cnt, C, hidx, hval, Ph, Kg):
    """ZUPT / ZARU / NHC scalars of epoch ``km`` (bit mask ``ck``; ``cons`` the
    ``Constraints`` bundle), sequential Joseph updates gated like the GNSS rows, added to
    the epoch's ``nis_k`` and ``cnt`` (in this order: the sums of the single loop).
    Returns them."""
    sig, c_res, c_var, c_acc = cons.sig, cons.res, cons.var, cons.acc
    quat_to_dcm_nb(q, C)
    for a in range(8):
        nh = 0
        nu = 0.0
        Rc = 0.0
        if a < 3 and (ck & 1) != 0:
            nh, nu = zupt_row(a, v, ivel, hidx, hval)
            Rc = sig[0] ** 2
        elif 3 <= a < 6 and (ck & 2) != 0:
            nh, nu = zaru_row(a - 3, C, w_last, w_ie_n, pidx, iatt, hidx, hval)
            Rc = sig[1] ** 2 + qpsd[iatt] / Tc_last
        elif a >= 6 and (ck & 4) != 0:
            nh, nu = nhc_row(a - 5, C, v, ivel, iatt, hidx, hval)
            Rc = sig[2] ** 2
        if nh == 0:
            continue
        res, Sc, okc = joseph_scalar(P, x, hidx, hval, nh, nu, Rc, Ph, Kg, gate)
        c_res[km, a] = res
        c_var[km, a] = Sc
        c_acc[km, a] = okc
        if okc:
            cnt += 1
            nis_k += res * res / Sc
    return nis_k, cnt
