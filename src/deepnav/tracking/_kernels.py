"""Compiled (numba) tracking kernel: N channels x K coherent intervals in one call.

Private module. The public entry point is :func:`deepnav.tracking.channel.run_channels`,
which packs parameters and state, and :class:`deepnav.tracking.reference.ReferenceChannel`
is the plain-Python implementation of the same step that this kernel is tested against.
The step, its equations and sign conventions are documented in
:mod:`deepnav.tracking.channel`; index constants below name the columns of the packed
parameter (``P_*``) and state (``S_*``) arrays and of the outputs (``O_*``, ``G_*``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# ---- packed per-channel parameters, shape (nch, NP)
P_FC = 0          # carrier frequency, Hz
P_RC = 1          # chip rate, chip/s
P_D = 2           # early-late spacing d, chips
P_C1P = 3         # PLL proportional gain, 1/s            (f += c1p * e_p)
P_C2P = 4         # PLL gain into frequency integrator, 1/s^2
P_C3P = 5         # PLL gain into frequency-rate integrator, 1/s^3
P_C2F = 6         # FLL gain into frequency integrator, 1/s
P_C3F = 7         # FLL gain into frequency-rate integrator, 1/s^2
P_DC1 = 8         # DLL proportional gain, 1/s
P_DC2 = 9         # DLL integrator gain, 1/s^2
P_DLL_TYPE = 10   # 0 normalised E-L power, 1 E-L power / A^2, 2 dot product / A^2
P_PLL_TYPE = 11   # 0 Costas atan (data), 1 atan2 (pilot), 2 linear Q / A_hat (pilot, known bits)
P_CODE_AID = 12   # 0 none, 1 carrier-aided DLL (own carrier NCO), 2 external code-Doppler aiding
P_CAR_AID = 13    # 1: external carrier aiding (Doppler + Doppler rate) enters the NCO
P_PLD_THR = 14    # phase-lock threshold on the filtered cos(2 dphi) estimate
P_PLD_ALPHA = 15  # first-order smoothing gain of the PLD, per 20-ms block
P_NLOST = 16      # consecutive blocks below threshold that declare loss of lock
P_REACQ = 17      # 1: on loss of lock re-initialise the NCOs from the aiding prediction
P_AMP_ALPHA = 18  # smoothing gain (per interval) of the signal-power estimate A^2
P_CN0_EST = 19    # 0 narrow-to-wide power ratio, 1 moments (M2M4), 2 power over known noise
P_L11 = 20        # lower Cholesky factor of the E/P/L noise correlation (6 entries)
P_L21 = 21
P_L22 = 22
P_L31 = 23
P_L32 = 24
P_L33 = 25
P_FLL_ON = 26     # 1 while the FLL discriminator is used (0: pure PLL)
P_KC = 27         # 20-ms blocks per C/N0 estimate
P_CN0_THR = 28    # code-lock threshold on the C/N0 estimate, dB-Hz
P_KDLL = 29       # DLL discriminator gain (depends on R and d; see channel.dll_gain_constant)
P_BL = 30         # 1: band-limited R from the table rtab[c], 0: ideal triangle
P_RT_X0 = 31      # first abscissa of rtab, chips
P_RT_DX = 32      # abscissa step of rtab, chips
P_SIGSCALE = 33   # signal scale R_B(0)^-1/2 (noise normalised to unit variance)
P_CAR_OPEN = 34   # 1: open carrier loop (vector FLL): NCO = external aiding only, the FLL
                  #    discriminator is measured (not fed back), lock = C/N0 detector only
P_PLD_KIND = 35   # phase-lock indicator: 0 NBD/NBP, 1 NBD/(m A_hat)^2 (cos 2 dphi), 2 NBI/(m A_hat) (cos dphi, pilot)
P_PLD_Z = 36      # > 0: phase-lock threshold designed for a false-alarm probability per block,
                  #    z sqrt(v0 alpha / (2 - alpha)) (tracking.detectors.pld_threshold; v0 from the
                  #    running power estimate for the normalised kinds); 0: fixed P_PLD_THR
NP = 37

# ---- packed per-channel state, shape (nch, NS)
S_TH = 0          # carrier NCO phase at the start of the next interval, cycles
S_FL = 1          # carrier loop-filter output (frequency added to aiding), Hz
S_X2 = 2          # frequency integrator, Hz
S_X3 = 3          # frequency-rate integrator, Hz/s
S_TAU = 4         # code NCO (replica) delay at the start of the next interval, chips
S_VC = 5          # DLL output (delay rate added to the aiding), chip/s
S_XC = 6          # DLL integrator, chip/s
S_IPREV = 7       # prompt I of the previous interval (FLL)
S_QPREV = 8
S_HAVEPREV = 9
S_AMP2 = 10       # smoothed signal power A^2 estimate (noise variance 1 per component)
S_PLD = 11        # filtered phase-lock indicator, cos(2 dphi) estimate
S_BI = 12         # running sums over the current 20-ms (bit) block: sum I_P
S_BQ = 13         # sum Q_P
S_BW = 14         # sum (I_P^2 + Q_P^2)
S_BCNT = 15       # intervals accumulated in the block
S_NPSUM = 16      # sum of NBP/WBP over blocks (NWPR)
S_M2 = 17         # sum |P|^2 over the estimation window (M2M4)
S_M4 = 18         # sum |P|^4
S_NBLK = 19       # blocks accumulated in the C/N0 window
S_CN0 = 20        # latest C/N0 estimate, dB-Hz
S_LOCK = 21       # 1 locked, 0 lost
S_LOWCNT = 22     # consecutive blocks with PLD below threshold
S_NREACQ = 23     # number of re-initialisations from aiding
S_OCNT = 24       # intervals accumulated in the current output epoch
S_TH0 = 25        # carrier NCO phase at the start of the current output epoch, cycles
S_SEC = 26        # sum of code-discriminator outputs in the output epoch, chips
S_SEP = 27        # sum of phase-discriminator outputs, cycles
S_NINT = 28       # intervals accumulated in the C/N0 window (M2M4)
S_T = 29          # channel time at the start of the next interval, s (interval count * T)
S_SEF = 30        # sum of FLL-discriminator outputs in the output epoch, Hz
S_ALIN = 31       # signal power A^2 estimate without prior (growing memory, then smoothed): linear
                  # discriminator and normalised lock indicators
S_NLIN = 32       # intervals in S_ALIN (growing-memory mean until 1 / P_AMP_ALPHA)
NS = 33

# ---- per-output-epoch outputs, shape (Kout, nch, NO)
O_PR = 0          # pseudorange from the code NCO at the epoch, m
O_PRR = 1         # pseudorange rate from the carrier NCO over the epoch window, m/s
O_CN0 = 2         # C/N0 estimate, dB-Hz
O_LOCK = 3        # lock flag
O_ECODE = 4       # mean code-discriminator output over the epoch, chips
O_EPH = 5         # mean phase-discriminator output over the epoch, cycles
O_T = 6           # epoch time (end of the window), s
O_EFREQ = 7       # mean FLL-discriminator output over the epoch, Hz (0 when not computed)
NO = 8

# ---- per-interval diagnostics, shape (K, nch, NG)
G_DPHI = 0        # true phase error (signal - replica) at mid interval, cycles
G_EPS = 1         # true code error (signal - replica delay), chips
G_DF = 2          # true frequency error, Hz
G_IP = 3
G_QP = 4
G_PLD = 5
G_EP = 6          # phase-discriminator output, cycles
G_EC = 7          # code-discriminator output, chips
G_FNCO = 8        # total carrier NCO frequency (mean over interval), Hz
NG = 9

TWO_PI = 2.0 * math.pi
NO_EXT = np.zeros((0, 1, 6))   # run_kernel ``ext``: no external correlators (the model)


@njit(cache=True)
def tri(x):
    """Ideal spreading-code autocorrelation (unit chip): max(0, 1 - |x|)."""
    a = abs(x)
    return 1.0 - a if a < 1.0 else 0.0


@njit(cache=True)
def _rtab(tab, x0, dx, x):
    """Linear interpolation in a tabulated correlation function (0 outside the table)."""
    u = (x - x0) / dx
    i = int(math.floor(u))
    if i < 0 or i >= tab.shape[0] - 1:
        return 0.0
    w = u - i
    return tab[i] * (1.0 - w) + tab[i + 1] * w


@njit(cache=True)
def _sinc(x):
    """sin(pi x)/(pi x)."""
    if abs(x) < 1e-12:
        return 1.0
    return math.sin(math.pi * x) / (math.pi * x)


LIN_A2_FLOOR = 0.2   # floor of A^2_hat in the linear discriminator (2 C/N0 T = 0.2: 7 dB-Hz at 20 ms)


@njit(cache=True)
def pll_linear_cyc(QP, a2):
    """Linear pilot phase discriminator (known bits), cycles: ``Q / A_hat / (2 pi)``,
    ``A_hat = sqrt(max(a2, LIN_A2_FLOOR))`` from the smoothed power estimate (unit noise
    per component), clipped to +/- 1/2 cycle. Mean ``sin(2 pi dphi) / (2 pi)`` (unit slope,
    sign right over +/- 1/2 cycle), noise ``1 / (2 C/N0 T)`` rad^2 at any C/N0: no
    arctangent penalty at low SNR."""
    a = math.sqrt(a2 if a2 > LIN_A2_FLOOR else LIN_A2_FLOOR)
    e = QP / a / TWO_PI
    if e > 0.5:
        return 0.5
    if e < -0.5:
        return -0.5
    return e


@njit(cache=True)
def run_kernel(T, noise_scale, n_out, m_blk,
               tau_s, th_s, f_s, cn0_dbhz, bit,
               aid_f, aid_fdot, aid_cdop, aid_tau,
               P, S, rng, out, diag, rtab, ext):
    """Advance ``nch`` channels over ``K`` intervals; update ``S`` in place.

    Arrays ``tau_s .. aid_tau`` have shape (K, nch); ``out`` (Kmax_out, nch, NO),
    ``diag`` (K, nch, NG) or (0, nch, NG) to skip, ``rtab`` (nch, NT) tabulated
    band-limited correlation (rows of ideal-triangle channels unused). Returns the number of output rows
    written. Noise: six standard normals per channel and interval, drawn from ``rng``
    in the order (interval, channel, [wI_E, wI_P, wI_L, wQ_E, wQ_P, wQ_L]).
    ``ext`` (Ke, nch, 6): external correlators (IE, QE, IP, QP, IL, QL, unit noise variance
    per component, e.g. sample-level ones): when Ke > 0 only the first min(K, Ke) intervals
    are run and take these instead of the model (no draws from ``rng``); the (K, nch)
    arrays may extend beyond (look-ahead of the re-initialisation). :data:`NO_EXT`: model.
    """
    K = tau_s.shape[0]
    nch = tau_s.shape[1]
    use_ext = ext.shape[0] > 0
    Kr = K if not use_ext else min(K, ext.shape[0])
    do_diag = diag.shape[0] == K
    nrow = 0
    wrow = np.zeros(nch, dtype=np.int64)
    for k in range(Kr):
        for c in range(nch):
            fc = P[c, P_FC]
            rc = P[c, P_RC]
            d = P[c, P_D]
            # ---- NCO over the interval
            if P[c, P_CAR_AID] > 0.5:
                f0 = aid_f[k, c] + S[c, S_FL]
                fdot = aid_fdot[k, c]
            else:
                f0 = S[c, S_FL]
                fdot = 0.0
            fmean = f0 + 0.5 * fdot * T
            th_mid = S[c, S_TH] + f0 * 0.5 * T + fdot * T * T / 8.0
            cmode = P[c, P_CODE_AID]
            if cmode > 1.5:
                taudot = -aid_cdop[k, c] + S[c, S_VC]
            elif cmode > 0.5:
                taudot = -fmean * rc / fc + S[c, S_VC]
            else:
                taudot = S[c, S_VC]
            tau_mid = S[c, S_TAU] + 0.5 * taudot * T
            # ---- true errors and correlator model
            eps = tau_s[k, c] - tau_mid
            dphi = th_s[k, c] - th_mid
            df = f_s[k, c] - fmean
            amp = math.sqrt(2.0 * 10.0 ** (0.1 * cn0_dbhz[k, c]) * T) * _sinc(df * T) * bit[k, c]
            if P[c, P_BL] > 0.5:
                x0 = P[c, P_RT_X0]
                dx = P[c, P_RT_DX]
                sg = P[c, P_SIGSCALE]
                rE = sg * _rtab(rtab[c], x0, dx, eps + 0.5 * d)
                rP = sg * _rtab(rtab[c], x0, dx, eps)
                rL = sg * _rtab(rtab[c], x0, dx, eps - 0.5 * d)
            else:
                rE = tri(eps + 0.5 * d)
                rP = tri(eps)
                rL = tri(eps - 0.5 * d)
            if use_ext:
                IE = ext[k, c, 0]
                QE = ext[k, c, 1]
                IP = ext[k, c, 2]
                QP = ext[k, c, 3]
                IL = ext[k, c, 4]
                QL = ext[k, c, 5]
            else:
                cph = math.cos(TWO_PI * dphi)
                sph = math.sin(TWO_PI * dphi)
                w0 = rng.standard_normal()
                w1 = rng.standard_normal()
                w2 = rng.standard_normal()
                w3 = rng.standard_normal()
                w4 = rng.standard_normal()
                w5 = rng.standard_normal()
                l11 = P[c, P_L11]
                l21 = P[c, P_L21]
                l22 = P[c, P_L22]
                l31 = P[c, P_L31]
                l32 = P[c, P_L32]
                l33 = P[c, P_L33]
                IE = amp * rE * cph + noise_scale * (l11 * w0)
                IP = amp * rP * cph + noise_scale * (l21 * w0 + l22 * w1)
                IL = amp * rL * cph + noise_scale * (l31 * w0 + l32 * w1 + l33 * w2)
                QE = amp * rE * sph + noise_scale * (l11 * w3)
                QP = amp * rP * sph + noise_scale * (l21 * w3 + l22 * w4)
                QL = amp * rL * sph + noise_scale * (l31 * w3 + l32 * w4 + l33 * w5)
            # ---- signal power estimate (noise power 2 noise_scale^2 removed)
            pp = IP * IP + QP * QP
            a2 = S[c, S_AMP2] + P[c, P_AMP_ALPHA] * (pp - 2.0 * noise_scale * noise_scale - S[c, S_AMP2])
            S[c, S_AMP2] = a2
            a2n = a2 if a2 > 1e-3 else 1e-3
            # ---- discriminators
            # power estimate without prior (linear discriminator, normalised lock indicators):
            # running mean from the channel start, then the same smoothing as A^2 (an
            # optimistic prior narrows the loop and biases the indicator low)
            nl = S[c, S_NLIN] + 1.0
            gl = 1.0 / nl if 1.0 / nl > P[c, P_AMP_ALPHA] else P[c, P_AMP_ALPHA]
            S[c, S_ALIN] += gl * (pp - 2.0 * noise_scale * noise_scale - S[c, S_ALIN])
            S[c, S_NLIN] = nl
            if P[c, P_PLL_TYPE] > 1.5:
                ep = pll_linear_cyc(QP, S[c, S_ALIN])
            elif P[c, P_PLL_TYPE] > 0.5:
                ep = math.atan2(QP, IP) / TWO_PI
            elif IP != 0.0:
                ep = math.atan(QP / IP) / TWO_PI
            else:
                ep = 0.25 if QP > 0.0 else -0.25
            ef = 0.0
            copen = P[c, P_CAR_OPEN] > 0.5
            if (P[c, P_FLL_ON] > 0.5 or copen) and S[c, S_HAVEPREV] > 0.5:
                cross = S[c, S_IPREV] * QP - S[c, S_QPREV] * IP
                dot = S[c, S_IPREV] * IP + S[c, S_QPREV] * QP
                if P[c, P_PLL_TYPE] > 0.5:
                    ef = math.atan2(cross, dot) / (TWO_PI * T)
                elif dot != 0.0:
                    ef = math.atan(cross / dot) / (TWO_PI * T)
            S[c, S_IPREV] = IP
            S[c, S_QPREV] = QP
            S[c, S_HAVEPREV] = 1.0
            pE = IE * IE + QE * QE
            pL = IL * IL + QL * QL
            dt = P[c, P_DLL_TYPE]
            if dt < 0.5:
                den = pL + pE
                ec = P[c, P_KDLL] * (pL - pE) / den if den > 0.0 else 0.0
            elif dt < 1.5:
                ec = P[c, P_KDLL] * (pL - pE) / a2n
            else:
                ec = P[c, P_KDLL] * ((IL - IE) * IP + (QL - QE) * QP) / a2n
            # ---- loop filters (rectangular integrators)
            if not copen:
                S[c, S_X3] += T * (P[c, P_C3P] * ep + P[c, P_C3F] * ef)
                S[c, S_X2] += T * (S[c, S_X3] + P[c, P_C2P] * ep + P[c, P_C2F] * ef)
                S[c, S_FL] = S[c, S_X2] + P[c, P_C1P] * ep
            S[c, S_XC] += T * P[c, P_DC2] * ec
            S[c, S_VC] = S[c, S_XC] + P[c, P_DC1] * ec
            # ---- NCO update to the end of the interval
            S[c, S_TH] += f0 * T + 0.5 * fdot * T * T
            S[c, S_TAU] += taudot * T
            S[c, S_T] += T
            # ---- lock detector and C/N0 estimator over 20-ms (bit-aligned) blocks
            S[c, S_BI] += IP
            S[c, S_BQ] += QP
            S[c, S_BW] += pp
            S[c, S_BCNT] += 1.0
            S[c, S_M2] += pp
            S[c, S_M4] += pp * pp
            S[c, S_NINT] += 1.0
            if S[c, S_BCNT] >= m_blk - 0.5:
                bi = S[c, S_BI]
                bq = S[c, S_BQ]
                nbp = bi * bi + bq * bq
                nbd = bi * bi - bq * bq
                pk = P[c, P_PLD_KIND]
                if pk < 0.5:
                    c2 = nbd / nbp if nbp > 0.0 else 0.0
                else:
                    # normalised by the signal-power estimate: unbiased at any C/N0 (module doc
                    # of channel), E[NBD] = (m A)^2 cos 2 dphi, E[NBI] = m A cos dphi
                    ah2 = S[c, S_ALIN]
                    if ah2 < LIN_A2_FLOOR:
                        ah2 = LIN_A2_FLOOR
                    mm = float(m_blk)
                    c2 = nbd / (mm * mm * ah2) if pk < 1.5 else bi / (mm * math.sqrt(ah2))
                S[c, S_PLD] += P[c, P_PLD_ALPHA] * (c2 - S[c, S_PLD])
                if S[c, S_BW] > 0.0:
                    S[c, S_NPSUM] += nbp / S[c, S_BW]
                S[c, S_NBLK] += 1.0
                S[c, S_BI] = 0.0
                S[c, S_BQ] = 0.0
                S[c, S_BW] = 0.0
                S[c, S_BCNT] = 0.0
                thr = P[c, P_PLD_THR]
                if P[c, P_PLD_Z] > 0.0:
                    # designed for a false-alarm probability per block (tracking.detectors):
                    # H0 = carrier phase uniform (out of lock), variance v0 of one block's
                    # indicator, first-order smoothing alpha -> variance v0 alpha / (2 - alpha)
                    al = P[c, P_PLD_ALPHA]
                    if pk < 0.5:
                        v0 = 0.5
                    else:
                        a2r = S[c, S_ALIN]
                        if a2r < LIN_A2_FLOOR:
                            a2r = LIN_A2_FLOOR
                        rho = m_blk * a2r / (2.0 * noise_scale * noise_scale)
                        v0 = 0.5 + 2.0 / rho + 1.0 / (rho * rho) if pk < 1.5 else 0.5 + 0.5 / rho
                    thr = P[c, P_PLD_Z] * math.sqrt(v0 * al / (2.0 - al))
                if not copen:
                    if S[c, S_PLD] < thr:
                        S[c, S_LOWCNT] += 1.0
                    else:
                        S[c, S_LOWCNT] = 0.0
                        S[c, S_LOCK] = 1.0
                    if S[c, S_LOWCNT] >= P[c, P_NLOST] - 0.5:
                        S[c, S_LOCK] = 0.0
                if S[c, S_NBLK] >= P[c, P_KC] - 0.5:
                    if P[c, P_CN0_EST] < 0.5:
                        mu = S[c, S_NPSUM] / S[c, S_NBLK]
                        num = mu - 1.0
                        dnm = m_blk - mu
                        if num > 0.0 and dnm > 0.0:
                            S[c, S_CN0] = 10.0 * math.log10(num / dnm / T)
                    elif P[c, P_CN0_EST] > 1.5:
                        # known noise floor: E|P|^2 = 2 C/N0 T + 2 noise_scale^2
                        m2 = S[c, S_M2] / S[c, S_NINT]
                        ps = 0.5 * (m2 - 2.0 * noise_scale * noise_scale)
                        S[c, S_CN0] = 10.0 * math.log10(ps / T) if ps > 1e-12 else -99.0
                    else:
                        m2 = S[c, S_M2] / S[c, S_NINT]
                        m4 = S[c, S_M4] / S[c, S_NINT]
                        ps2 = 2.0 * m2 * m2 - m4
                        if ps2 > 0.0:
                            ps = math.sqrt(ps2)
                            pn = m2 - ps
                            if pn > 0.0:
                                S[c, S_CN0] = 10.0 * math.log10(ps / pn / T)
                    if S[c, S_CN0] < P[c, P_CN0_THR]:
                        S[c, S_LOCK] = 0.0          # code-lock (C/N0) detector
                    elif copen:
                        S[c, S_LOCK] = 1.0
                    S[c, S_NPSUM] = 0.0
                    S[c, S_NBLK] = 0.0
                    S[c, S_M2] = 0.0
                    S[c, S_M4] = 0.0
                    S[c, S_NINT] = 0.0
            # ---- measurement output
            S[c, S_SEC] += ec
            S[c, S_SEP] += ep
            S[c, S_SEF] += ef
            S[c, S_OCNT] += 1.0
            if S[c, S_OCNT] >= n_out - 0.5:
                j = wrow[c]
                if j < out.shape[0]:
                    lam = 299792458.0 / fc
                    win = S[c, S_OCNT] * T
                    out[j, c, O_PR] = S[c, S_TAU] * 299792458.0 / rc
                    out[j, c, O_PRR] = -lam * (S[c, S_TH] - S[c, S_TH0]) / win
                    out[j, c, O_CN0] = S[c, S_CN0]
                    out[j, c, O_LOCK] = S[c, S_LOCK]
                    out[j, c, O_ECODE] = S[c, S_SEC] / S[c, S_OCNT]
                    out[j, c, O_EPH] = S[c, S_SEP] / S[c, S_OCNT]
                    out[j, c, O_T] = S[c, S_T]
                    out[j, c, O_EFREQ] = S[c, S_SEF] / S[c, S_OCNT]
                wrow[c] = j + 1
                S[c, S_OCNT] = 0.0
                S[c, S_TH0] = S[c, S_TH]
                S[c, S_SEC] = 0.0
                S[c, S_SEP] = 0.0
                S[c, S_SEF] = 0.0
            if do_diag:
                diag[k, c, G_DPHI] = dphi
                diag[k, c, G_EPS] = eps
                diag[k, c, G_DF] = df
                diag[k, c, G_IP] = IP
                diag[k, c, G_QP] = QP
                diag[k, c, G_PLD] = S[c, S_PLD]
                diag[k, c, G_EP] = ep
                diag[k, c, G_EC] = ec
                diag[k, c, G_FNCO] = fmean
            # ---- loss of lock -> re-initialise from the aiding prediction (no search)
            if S[c, S_LOCK] < 0.5 and P[c, P_REACQ] > 0.5 and P[c, P_CAR_AID] > 0.5 and not copen and k + 1 < K:
                S[c, S_TAU] = aid_tau[k + 1, c] + 0.5 * aid_cdop[k + 1, c] * T
                S[c, S_FL] = 0.0
                S[c, S_X2] = 0.0
                S[c, S_X3] = 0.0
                S[c, S_XC] = 0.0
                S[c, S_VC] = 0.0
                S[c, S_HAVEPREV] = 0.0
                S[c, S_PLD] = 1.0
                S[c, S_LOWCNT] = 0.0
                S[c, S_LOCK] = 1.0
                S[c, S_NREACQ] += 1.0
    for c in range(nch):
        if wrow[c] > nrow:
            nrow = wrow[c]
    return nrow
