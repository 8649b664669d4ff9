"""Slots of the engine's state vectors, named once (numba-visible module constants).

``nav_s`` (NAV_SIZE = 74,) float: the nominal state and the loop's accumulators of one
:class:`deepnav.estimation.engine.FilterSession`; ``cnt_s`` (CNT_SIZE = 4,) int64: its
counters. Each block is the half-open slice ``[X_LO, X_HI)``; use them as
``nav_s[Q_LO:Q_HI]`` (numba folds the constants). Frames and units:

=========  ========  ================================================================
slots      name      meaning
=========  ========  ================================================================
0:4        Q         attitude quaternion q_nb, scalar first (body -> nav frame l or e)
4:7        V         velocity in the nav frame, m/s
7:10       R         position in the nav frame, m (frame 'l': from the launch point)
10:12      CLK       receiver clock: cdt (m), cddt (m/s)
12:39      P         27 instrument compensation parameters (``imu.model.PARAM_NAMES``)
39:42      DTHP      previous compensated rate increment (coning), rad
42:45      DVP       previous compensated velocity increment (sculling), m/s
45:48      WACC      accumulated dtheta since the last covariance epoch, rad (then rad/s)
48:51      FACC      accumulated dv since the last covariance epoch, m/s (then m/s^2)
51:54      WLAST     mean compensated body rate of the last covariance interval, rad/s
54         TACC      time accumulated since the last covariance propagation, s
55:60      ISB       nominal inter-system biases per system G E C R J, m (G: reference)
60:69      GG        G_g_hat, g-dependent gyro bias compensation, row-major, rad/s/(m/s^2)
69:72      CLR       TDCP clone: nominal antenna position at the last phase epoch, nav frame, m
72         CLC       TDCP clone: nominal receiver clock cdt at that epoch, m
73         CLOK      1.0 when the clone holds a phase epoch of this session, else 0.0
=========  ========  ================================================================

``cnt_s``: C_SACC samples since the last covariance propagation, C_OUT next output
row, C_POUT next stored full covariance, C_STARTED 1 once the first sample ran.
"""
Q_LO, Q_HI = 0, 4
V_LO, V_HI = 4, 7
R_LO, R_HI = 7, 10
CLK_LO, CLK_HI = 10, 12
P_LO, P_HI = 12, 39
DTHP_LO, DTHP_HI = 39, 42
DVP_LO, DVP_HI = 42, 45
WACC_LO, WACC_HI = 45, 48
FACC_LO, FACC_HI = 48, 51
WLAST_LO, WLAST_HI = 51, 54
TACC = 54
ISB_LO, ISB_HI = 55, 60
GG_LO, GG_HI = 60, 69
CLR_LO, CLR_HI = 69, 72
CLC = 72
CLOK = 73
NAV_SIZE = 74

C_SACC, C_OUT, C_POUT, C_STARTED = 0, 1, 2, 3
CNT_SIZE = 4
