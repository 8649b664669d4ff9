"""deepnav: INS/GNSS tight and deep coupling with online estimation of inertial
instrument errors.

Conventions (used everywhere in the package)
-------------------------------------------
Frames
    ``i`` ECI of the run (coincides with ECEF at processing time t = 0, does not
    rotate); ``e`` ECEF (WGS-84); ``l`` launch-inertial (origin at the launch point,
    axes fixed in inertial space at launch: x horizontal along the launch azimuth,
    y up along the geodetic normal, z = x cross y); ``n`` local level **NED**;
    ``b`` body = IMU axes; ``a`` antenna.
Vectors and rotations
    ``v_a`` is a vector resolved in frame a. ``C_ab`` takes b-coordinates to
    a-coordinates (``v_a = C_ab @ v_b``, ``C_ac = C_ab @ C_bc``). Quaternions ``q_ab``
    have the same meaning, **scalar first**, Hamilton product. ``w_ab_c`` is the rate
    of frame b relative to a, resolved in c (``w_ie_e``, ``w_ib_b``).
Error states
    ``dr = r_hat - r``, ``dv = v_hat - v``, attitude ``C_nb_hat = (I - [phi x]) C_nb``;
    instrument and clock error states are residuals ``true - estimated``.
Instrument errors
    ``b, s, m_ij, k2`` (accelerometers) and ``d, e, n_ij`` (gyros), the names of the
    paper, used for truth, filter-state labels and output columns
    (:data:`deepnav.imu.PARAM_NAMES`).
Units
    SI and radians inside the library; human units (deg, arcmin, deg/h, g0, ppm)
    only at the edges (scenario files, CLI, plots), converted once on load with the
    named constants of :mod:`deepnav.constants`. Names that leave SI say so
    (``el_deg``, ``pr_sigma_m``).
Shapes
    Component axis last: a time series of vectors is ``(N, 3)``, of rotation matrices
    ``(N, 3, 3)``; a state ``(n,)``, its covariance ``(n, n)``.
Time
    One processing clock: float seconds since the run epoch ``t0``; sensors are
    matched by integer sample index. Absolute GNSS time is :class:`deepnav.time.GpsTime`
    (week, seconds of week).

The pipeline reads top to bottom in :mod:`deepnav.pipeline`.
"""
__version__ = "0.1.0"
