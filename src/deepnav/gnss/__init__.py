"""GNSS ephemerides and satellite states.

Modules (import them directly; this package file stays light):

- :mod:`deepnav.gnss.rinex_nav` -- RINEX 2/3/4 navigation reader -> :class:`NavigationData`
- :mod:`deepnav.gnss.ephemeris` -- structure-of-arrays ephemeris store, Keplerian
  satellite position/velocity/clock (GPS LNAV, Galileo I/NAV+F/NAV, BeiDou D1/D2)
- :mod:`deepnav.gnss.sp3` -- SP3-a/c/d precise orbits with Lagrange interpolation
- :mod:`deepnav.gnss.clock_file` -- RINEX clock files (AS records)
- :mod:`deepnav.gnss.constellation` -- nominal GPS 24-slot and BeiDou constellations
- :mod:`deepnav.gnss.errors` -- :class:`FormatError`

Conventions: SI units (m, m/s, s), ECEF frame ``e``, arrays with the component axis
last, absolute time as GPST (integer week, float seconds of week).
"""
