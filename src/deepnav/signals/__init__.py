"""Sample-level GNSS front end: IF/baseband sample files, an IF signal generator, FFT
acquisition, sample-level E/P/L correlators with NCOs feeding the tracking loops of
:mod:`deepnav.tracking`, and coarse-time (snapshot) positioning from code phases.

Modules: ``frontend`` (format registry, reader, writer), ``generator`` (quantised IF
samples from the correlator model's truth), ``acquisition`` (parallel code-phase search),
``_kernels`` (numba correlators, private), ``sample_channel`` (sample-level tracking),
``snapshot`` (coarse-time navigation). See docs/signals.md.
"""
