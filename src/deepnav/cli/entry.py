"""The ``deepnav`` console script. ``deepnav spp ...`` with well-formed options runs from
here without importing typer, click or rich (~50-60 ms of a ~0.4 s station-day SPP,
issue 22): :mod:`argparse` reads the same options as the typer command of
:mod:`deepnav.cli.spp` and calls the same body (:func:`deepnav.cli.spp_run.spp_main`), so
outputs, messages and exit codes are those of the typer command. Anything else -- every
other command, ``--help``, no argument, and any option the quick parse does not accept
(an unknown option, a missing value, a bad number: typer then prints its one ``error:``
usage line and exits 2) -- goes to the typer app (:data:`deepnav.cli.main.app`)
unchanged. ``tests/cli/test_entry.py`` holds the two paths equal."""
from __future__ import annotations

import os
import sys

__all__ = ["main", "parse_spp"]


class _NotQuick(Exception):
    """The quick parse declines: the typer app parses (and reports) instead."""


def parse_spp(argv: list[str]) -> dict | None:
    """The options of ``deepnav spp`` (the arguments after ``spp``) as the keywords of
    :func:`~deepnav.cli.spp_run.spp_main`, or None when the typer command should parse
    them (help, usage errors, anything unusual)."""
    import argparse
    from pathlib import Path

    class _P(argparse.ArgumentParser):
        def error(self, message):            # never print or exit here: typer reports
            raise _NotQuick(message)

    if any(a in ("-h", "--help") for a in argv) or not argv:
        return None
    p = _P(prog="deepnav spp", add_help=False, allow_abbrev=False)
    p.add_argument("obs")
    p.add_argument("nav", nargs="?", default=None)
    p.add_argument("-o", "--out", required=True)
    p.add_argument("--el-mask", dest="el_mask_deg", type=float, default=10.0)
    p.add_argument("--raim", dest="raim", action="store_true", default=True)
    p.add_argument("--no-raim", dest="raim", action="store_false")
    p.add_argument("--pfa", dest="p_fa", type=float, default=1e-3)
    p.add_argument("--systems", default="GEC")
    p.add_argument("--freq", default="auto")
    p.add_argument("--plots", dest="plots", action="store_true", default=True)
    p.add_argument("--no-plots", dest="plots", action="store_false")
    p.add_argument("--force", action="store_true", default=False)
    p.add_argument("--dcb", default=None)
    p.add_argument("--smooth", type=int, default=0)
    try:
        a = p.parse_intermixed_args(argv)
    except _NotQuick:
        return None
    # a value that starts like an option (typer would take '-o --force' as OUT = '--force'
    # or refuse it): let typer decide
    for v in (a.obs, a.nav, a.out, a.systems, a.freq, a.dcb):
        if isinstance(v, str) and v.startswith("-"):
            return None
    return dict(obs=Path(a.obs), nav=None if a.nav is None else Path(a.nav), out=Path(a.out),
                el_mask_deg=a.el_mask_deg, raim=a.raim, p_fa=a.p_fa, systems=a.systems, freq=a.freq,
                plots=a.plots, force=a.force, dcb=None if a.dcb is None else Path(a.dcb), smooth=a.smooth)


def main() -> None:
    argv = sys.argv[1:]
    if argv[:1] == ["spp"]:
        kw = parse_spp(argv[1:])
        if kw is not None:
            # SPP's linear algebra is batches of 4x4 to 7x7 systems: OpenBLAS's thread pool
            # only costs CPU on a shared machine; a user's setting is kept (cli.main does the same)
            os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
            from .spp_run import spp_main
            try:
                rc = spp_main(**kw)
            except KeyboardInterrupt:
                print("error: interrupted (nothing written)", file=sys.stderr)
                rc = 130
            sys.exit(rc)
    from .main import app
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
